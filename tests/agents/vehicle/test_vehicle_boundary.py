"""agents/vehicle must not import sim (a real PX4 and radio replace sim), nor show NED."""

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[3] / "agents" / "vehicle"


def imported_modules(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


def test_agents_vehicle_never_imports_sim_or_pymavlink():
    files = sorted(PKG.glob("*.py"))
    assert len(files) >= 6
    for f in files:
        for mod in imported_modules(f):
            assert not (mod == "sim" or mod.startswith("sim.")), f"{f.name} imports {mod}"
            assert not mod.startswith("pymavlink"), f"{f.name} imports {mod}"


def test_public_surface_is_enu_only():
    import agents.vehicle as av

    names = " ".join(dir(av.Vehicle))
    assert "ned" not in names.lower()
    for name in ("position_W", "velocity_W", "q_BW", "set_pva", "offboard_start", "take_off"):
        assert hasattr(av.Vehicle, name)
