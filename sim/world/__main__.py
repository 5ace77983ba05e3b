import sys

from sim.world.main import main

sys.exit(main())
