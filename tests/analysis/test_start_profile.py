"""Compile and launch accounting of warp_humanoid.analysis.start_profile on a hand-made Warp module
of two kernels, in an empty kernel cache: a cold load compiles both, the never-launched list is
exactly the kernel not launched, a launch during graph capture counts, and a warm load compiles
nothing."""

from __future__ import annotations

import pytest
import warp as wp
from warp._src import context

from kernel_pair import kernel_pair
from warp_humanoid.analysis.start_profile import (
    StartRecorder, interval_union_s, module_profiles, profile_table, start_totals,
)

PAIR = kernel_pair("start_profile_pair")
MODULE, add_one, scale_two = PAIR.module, PAIR.add_one, PAIR.scale_two
ADD, SCALE = add_one.key, scale_two.key


@pytest.fixture
def cold_cache(tmp_path):
    """An empty Warp kernel cache for the test; the pair module is unloaded before and after."""
    with PAIR.in_empty_cache(str(tmp_path / "cache")):
        yield


def pair_profile(record):
    (p,) = [p for p in module_profiles(record) if p.module == MODULE.name]
    return p


def test_a_cold_load_compiles_both_kernels_and_lists_the_unlaunched_one(cold_cache):
    a = wp.zeros(4, dtype=wp.float32, device="cpu")
    launch, load = wp.launch, context.Module.load
    with StartRecorder() as rec:
        assert wp.launch is not launch
        wp.launch(add_one, dim=4, inputs=[a], device="cpu")
        wp.launch(add_one, dim=4, inputs=[a], device="cpu")
    assert a.numpy().tolist() == [2.0] * 4
    p = pair_profile(rec.record)
    assert (p.loads, p.compiled_loads) == (1, 1) and p.compile_s > 0
    assert sorted(k.key for k in p.kernels) == sorted([ADD, SCALE])
    assert [k.key for k in p.launched] == [ADD]
    assert [k.key for k in p.never_launched] == [SCALE]
    assert all(k.symbol.startswith(k.key + "_") for k in p.kernels)
    totals = start_totals(rec.record)
    assert totals.kernels_never_launched >= 1 and totals.share_with_unlaunched > 0
    assert SCALE in profile_table([p], start_totals(rec.record))
    assert wp.launch is launch   # Warp's own functions are back
    assert context.Module.load is load


def test_a_launch_during_graph_capture_counts_and_a_warm_load_compiles_nothing(cold_cache):
    a = wp.zeros(4, dtype=wp.float32, device="cpu")
    with StartRecorder() as rec:
        wp.launch(add_one, dim=4, inputs=[a], device="cpu")
        with wp.ScopedDevice("cpu"), wp.ScopedCapture() as cap:
            wp.launch(scale_two, dim=4, inputs=[a], device="cpu")
        wp.capture_launch(cap.graph)
    assert a.numpy().tolist() == [2.0] * 4
    assert pair_profile(rec.record).never_launched == ()

    MODULE.unload()   # the binary stays in the cache: the next load reads it
    with StartRecorder() as warm:
        wp.launch(add_one, dim=4, inputs=[a], device="cpu")
    p = pair_profile(warm.record)
    assert (p.loads, p.compiled_loads, p.compile_s) == (1, 0, 0.0)
    assert [k.key for k in p.never_launched] == [SCALE]   # the module holds it, cached or not
    assert start_totals(warm.record).kernels_compiled == 0


def test_an_entry_point_query_outside_a_launch_is_not_a_launch(cold_cache):
    a = wp.zeros(4, dtype=wp.float32, device="cpu")
    with StartRecorder() as rec:
        wp.launch(add_one, dim=4, inputs=[a], device="cpu")
        (exec_,) = MODULE.execs.values()   # the executable that the launch loaded
        exec_.get_kernel_hooks(scale_two)
    assert [k.key for k in pair_profile(rec.record).never_launched] == [SCALE]


def test_interval_union_counts_overlaps_once():
    assert interval_union_s([(0.0, 2.0), (1.0, 3.0), (5.0, 6.0), (5.5, 5.7)]) == pytest.approx(4.0)
    assert interval_union_s([]) == 0.0


@pytest.mark.parametrize("argv, names", [(["--task", "nope"], "--task 'nope'"), (["--steps", "-1"], "--steps -1"),
                                         (["--num-envs", "0"], "--num-envs 0")])
def test_profile_start_refuses_bad_input_in_one_line(script_error, argv, names):
    err = script_error("profile_start", *argv)
    assert err.startswith("error: ") and names in err and err.count("\n") == 1
