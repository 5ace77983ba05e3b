import sys

from gcs.node import main

sys.exit(main())
