"""Every package imports, and the agents and the GCS never load the simulator (a real PX4 and a real
radio must be able to replace it)."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _loaded_sim_modules(modules: list[str]) -> list[str]:
    code = ("import importlib, sys\n"
            f"for m in {modules!r}: importlib.import_module(m)\n"
            "print(sorted(m for m in sys.modules if m == 'sim' or m.startswith('sim.')))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    return eval(out.stdout.strip())


def test_agents_and_gcs_never_import_sim():
    assert _loaded_sim_modules(["agents.explorer", "agents.photographer", "agents.vehicle", "gcs.node",
                                "gcs.core"]) == []


def test_protocol_imports_no_other_package():
    code = ("import importlib, pkgutil, sys, protocol\n"
            "for m in pkgutil.iter_modules(protocol.__path__): importlib.import_module('protocol.' + m.name)\n"
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'sim', 'agents', 'gcs', 'deploy'}))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("package", ["protocol", "sim", "agents", "gcs", "deploy"])
def test_every_module_imports(package):
    code = ("import importlib, pkgutil\n"
            f"pkg = importlib.import_module({package!r})\n"
            "for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
            "    if not m.name.endswith('__main__'): importlib.import_module(m.name)\n")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True, timeout=120)


def test_benchmarks_import():
    subprocess.run([sys.executable, "-c", "import benchmarks.scp_bench, benchmarks.compare_planners, "
                    "benchmarks.autopilot_cpu"], cwd=ROOT, check=True, timeout=120)
