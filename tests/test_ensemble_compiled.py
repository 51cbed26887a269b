"""The compiled ensemble path (``ensemble/compiled_rows.py``): each row stepped by its own
compiled Newton step equals a single run of its parameter set (svZeroDSolver's 1e-7 rule), a
diverging row is marked while the rows beside it give the same bits as without it, and chunks
the path cannot run go to the copies path."""
from __future__ import annotations

import numpy as np
import pytest

import rom2fmu
import rom2fmu.ensemble as ens
from rom2fmu.ensemble import batch, compiled_rows
from rom2fmu.pipeline import as_network
from test_ensemble import assert_rule, cap_summaries, random_rows, tree, with_row

pytest.importorskip("numba")


def rows_of(config: dict, frame) -> tuple:
    """The network as an ensemble runs it and the frame's rows as parameter dicts."""
    net = batch.fixed_cycles(as_network(config), None)
    table = ens.resolve_samples(net, frame)
    return net, [table.row(i) for i in range(len(table))]


def test_compiled_rows_equal_single_runs(monkeypatch):
    """A tree with stenoses (nonlinear), RCR, resistance and coronary outlets (an initial state
    taken after the steady start) and a scaled inflow: each row as its own single run."""
    config = tree(seed=5)
    frame = random_rows(config, 5, seed=21)
    net, rows = rows_of(config, frame)
    summaries, errors, wave = compiled_rows.solve_rows(net, rows, waveforms=True)
    assert errors == [None] * 5
    assert wave.shape == (5, 101, 2 * len(ens.summaries.caps(net)))
    result = rom2fmu.ensemble(config, frame, chunk_size=3)  # run_chunk takes this path
    np.testing.assert_array_equal(result.summaries, summaries)
    size = len(compiled_rows.Simulator(net).variable_names)
    monkeypatch.setattr(compiled_rows, "FACTOR_BYTES", 2 * 16 * size ** 2)  # passes of 2 rows: the same bits
    np.testing.assert_array_equal(compiled_rows.solve_rows(net, rows, waveforms=False)[0], summaries)
    for i in range(5):
        assert_rule(result, i, cap_summaries(config, rom2fmu.simulate(with_row(config, frame.iloc[i].to_dict()))))


def test_a_diverging_row_is_marked_and_its_neighbours_are_unchanged():
    config = tree(seed=6)
    root = "branch0_seg0.stenosis_coefficient"
    frame = random_rows(config, 4, seed=2)
    frame[root] = config["vessels"][0]["zero_d_element_values"]["stenosis_coefficient"]
    bad = frame.copy()
    bad.loc[2, root] = 1e8
    net, rows = rows_of(config, bad)
    summaries, errors, _ = compiled_rows.solve_rows(net, rows, waveforms=False)
    assert errors[2].startswith("Newton's method did not converge at t = ")
    assert "the largest residual" in errors[2] and "in block '" in errors[2]
    assert [e is None for e in errors] == [True, True, False, True]
    assert np.isnan(summaries[2]).all()
    _, good_rows = rows_of(config, frame.iloc[[0, 1, 3]].reset_index(drop=True))
    alone, _, _ = compiled_rows.solve_rows(net, good_rows, waveforms=False)
    np.testing.assert_array_equal(summaries[[0, 1, 3]], alone)  # rows do not see each other


def test_chunks_it_cannot_run_go_to_the_copies_path(monkeypatch):
    config = tree(seed=3)
    frame = random_rows(config, 2, seed=4)
    net, rows = rows_of(config, frame)
    compiled = compiled_rows.solve_rows(net, rows, waveforms=False)[0]
    monkeypatch.setenv("ROM2FMU_SOLVER", "numpy")
    with pytest.raises(compiled_rows.Unavailable, match="ROM2FMU_SOLVER"):
        compiled_rows.solve_rows(net, rows, waveforms=False)
    copies = batch.run_chunk(net, rows)
    assert copies.errors == [None, None]
    assert np.max(np.abs(copies.summaries - compiled) / (1 + np.abs(compiled))) <= 1e-7


def test_a_row_making_a_linear_vessel_nonlinear_goes_to_the_copies_path():
    """The tapes are recorded for the network's own nonlinear blocks: a row that gives a
    stenosis to a vessel without one runs with its chunk as copies (and equals its single run)."""
    config = tree(seed=3)
    config["vessels"][2]["zero_d_element_values"]["stenosis_coefficient"] = 0.0
    frame = random_rows(config, 2, seed=4).assign(**{"branch2_seg0.stenosis_coefficient": [0.0, 0.2]})
    net, rows = rows_of(config, frame)
    with pytest.raises(compiled_rows.Unavailable, match="makes the linear block branch2_seg0 nonlinear"):
        compiled_rows.solve_rows(net, rows, waveforms=False)
    result = rom2fmu.ensemble(config, frame)
    for i in range(2):
        assert_rule(result, i, cap_summaries(config, rom2fmu.simulate(with_row(config, frame.iloc[i].to_dict()))))


def test_the_install_warm_up_compiles_the_compiled_rows(monkeypatch):
    """``bootstrap.sh`` runs it so that a user's first ensemble does not compile the kernel:
    it must take the compiled rows (main() returns 1 when it cannot), not the copies."""
    from rom2fmu.ensemble import warm_up

    monkeypatch.setenv("ROM2FMU_AOT", "0")  # as main() runs it: the JIT, which gives the types to build
    assert warm_up.run_jit() is None


def test_the_kernel_built_ahead_of_time_gives_the_jits_bits_on_the_main_thread_only(monkeypatch):
    """The install builds ``rows_steps`` ahead of time too (``ensemble/warm_up.py``): a
    process's main thread runs it, with the JIT's bits; another thread (a Dask worker's task)
    takes the JIT, which releases the GIL."""
    import threading

    from rom2fmu.solver import ahead_of_time, kernels

    built = ahead_of_time.load_rows()
    if built is None:
        pytest.skip("the ensemble's kernel is not built here (python -m rom2fmu.ensemble.warm_up builds it)")
    assert compiled_rows._rows_kernel() == (built.rows_steps, True)
    other: list = []
    thread = threading.Thread(target=lambda: other.append(compiled_rows._rows_kernel()))
    thread.start()
    thread.join()
    assert other == [(kernels.rows_steps, False)]
    config = tree(seed=6)  # mixed outlets, stenoses, a scaled inflow
    net, rows = rows_of(config, random_rows(config, 5, seed=7))
    ours = compiled_rows.solve_rows(net, rows, waveforms=True)
    monkeypatch.setenv("ROM2FMU_AOT", "0")
    jit = compiled_rows.solve_rows(net, rows, waveforms=True)
    np.testing.assert_array_equal(ours[0], jit[0])
    np.testing.assert_array_equal(ours[2], jit[2])


def test_a_built_kernel_that_refuses_the_arguments_leaves_the_jit(monkeypatch):
    """The kernel built ahead of time takes one set of argument types (the warm-up's); where a
    chunk's differ it raises before its first step, and the JIT runs the chunk, not the copies."""
    class Module:
        @staticmethod
        def rows_steps(*args):
            raise TypeError("No matching definition for argument type(s)")

    from rom2fmu.solver import ahead_of_time

    monkeypatch.setattr(ahead_of_time, "load_rows", lambda: Module)
    config = tree(seed=6)
    net, rows = rows_of(config, random_rows(config, 3, seed=8))
    ours = compiled_rows.solve_rows(net, rows, waveforms=False)
    monkeypatch.setattr(ahead_of_time, "load_rows", lambda: None)
    np.testing.assert_array_equal(ours[0], compiled_rows.solve_rows(net, rows, waveforms=False)[0])
