"""The store of compiled subproblems: a loaded subproblem plans exactly what a freshly compiled
one does, a damaged entry is rebuilt, another configuration is another entry."""

import logging

import numpy as np

from agents.planners.scp import ScpConfig, ScpPlanner
from agents.planners.scp.compiled_store import CompiledStore
from agents.planners.scp.layout import warm_up_shapes
from agents.planners.scp.loop import SubproblemCache, dims_for

from .test_plan import _case

BOUNDS = {"lo_W": np.array([-40.0, -60.0, 0.0]), "hi_W": np.array([120.0, 60.0, 70.0])}


def _planner():
    boxes, _, _ = _case()
    return ScpPlanner(boxes, ScpConfig(), **BOUNDS)


def _first_dims(planner):
    return dims_for(warm_up_shapes(planner.cfg, planner.plan_boxes, 2)[0], planner.cfg)


def test_a_loaded_subproblem_plans_exactly_what_a_compiled_one_does(tmp_path):
    _, p0, req = _case(0)
    fresh = _planner()
    fresh.warm_up(2)  # no store: compiled here
    writer = _planner()
    store = CompiledStore(tmp_path, writer.cfg)
    writer.warm_up(2, store)
    assert store.built == len(writer.cache) and store.loaded == 0
    reader = _planner()
    again = CompiledStore(tmp_path, reader.cfg)
    reader.warm_up(2, again)
    assert again.loaded == len(reader.cache) == store.built and again.built == 0

    a = fresh.plan_cluster(p0, 0.0, [req], None)
    b = reader.plan_cluster(p0, 0.0, [req], None)
    assert a.ok and b.ok
    assert a.iterations == b.iterations
    np.testing.assert_array_equal(a.t_s, b.t_s)
    np.testing.assert_array_equal(a.p_W, b.p_W)
    np.testing.assert_array_equal(a.yaw_rad, b.yaw_rad)


def test_a_damaged_entry_is_rebuilt_and_replaced(tmp_path, caplog):
    planner = _planner()
    dims = _first_dims(planner)
    store = CompiledStore(tmp_path, planner.cfg)
    store.path_of(dims).write_bytes(b"\x80\x05not a pickle")
    with caplog.at_level(logging.WARNING):
        assert SubproblemCache(planner.cfg).warm(dims, store) == "built"
    assert "does not load" in caplog.text
    assert SubproblemCache(planner.cfg).warm(dims, CompiledStore(tmp_path, planner.cfg)) == "loaded"


def test_another_configuration_or_shape_is_another_entry(tmp_path):
    planner = _planner()
    dims = _first_dims(planner)
    a = CompiledStore(tmp_path, ScpConfig())
    b = CompiledStore(tmp_path, ScpConfig(solver_eps=ScpConfig().solver_eps * 10))
    assert a.path_of(dims) != b.path_of(dims)
    shapes = {dims_for(prob, planner.cfg) for prob in warm_up_shapes(planner.cfg, planner.plan_boxes, 2)}
    assert len({a.path_of(d) for d in shapes}) == len(shapes) > 1


def test_an_unusable_directory_only_costs_the_compile(tmp_path):
    planner = _planner()
    (tmp_path / "file").write_text("")
    store = CompiledStore(tmp_path / "file" / "scp", planner.cfg)  # a file where the directory goes
    assert SubproblemCache(planner.cfg).warm(_first_dims(planner), store) == "built"
    assert store.built == 1
