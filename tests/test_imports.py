"""Every package imports, and the agents and the GCS never load the simulator (a real PX4 and a real
radio must be able to replace it)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _loaded_sim_modules(modules: list[str]) -> list[str]:
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "print(sorted(m for m in sys.modules if m == 'sim' or m.startswith('sim.')))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    return eval(out.stdout.strip())


def test_agents_and_gcs_never_import_sim():
    assert (
        _loaded_sim_modules(["agents.explorer", "agents.photographer", "agents.vehicle", "gcs.node", "gcs.core"]) == []
    )


def test_protocol_imports_no_other_package():
    code = (
        "import importlib, pkgutil, sys, protocol\n"
        "for m in pkgutil.walk_packages(protocol.__path__, 'protocol.'): importlib.import_module(m.name)\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'sim', 'agents', 'gcs', 'deploy'}))"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_protocol_imports_zenoh_only_inside_its_transport_subpackage():
    # The contract (messages, codec, keys, geometry, scenario ...) must not know how messages travel:
    # import each of its modules alone and zenoh must stay unloaded; the transport does load it.
    code = (
        "import importlib, pkgutil, sys, protocol\n"
        "contract = [m.name for m in pkgutil.walk_packages(protocol.__path__, 'protocol.')\n"
        "            if not m.name.startswith('protocol.transport')]\n"
        "for name in contract: importlib.import_module(name)\n"
        "print(len(contract), 'zenoh' in sys.modules)\n"
        "importlib.import_module('protocol.transport.bus')\n"
        "print('zenoh' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    contract_line, transport_line = out.stdout.split("\n")[:2]
    count, loaded = contract_line.split()
    assert int(count) >= 8 and loaded == "False", f"a contract module loads zenoh: {out.stdout}"
    assert transport_line == "True"
    offenders = [
        str(p.relative_to(ROOT))
        for p in (ROOT / "protocol").rglob("*.py")
        if "transport" not in p.parts and re.search(r"^\s*(import|from)\s+zenoh\b", p.read_text(), re.M)
    ]
    assert offenders == []


@pytest.mark.parametrize("package", ["protocol", "sim", "agents", "gcs", "deploy"])
def test_every_module_imports(package):
    code = (
        "import importlib, pkgutil\n"
        f"pkg = importlib.import_module({package!r})\n"
        "for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
        "    if not m.name.endswith('__main__'): importlib.import_module(m.name)\n"
    )
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=120)


def test_benchmarks_import():
    subprocess.run(
        [sys.executable, "-c", "import benchmarks.scp_bench, benchmarks.compare_planners, benchmarks.autopilot_cpu"],
        cwd=ROOT,
        check=True,
        timeout=120,
    )
