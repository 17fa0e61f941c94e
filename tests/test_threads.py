"""The solver's BLAS runs on one thread, and the caller's setting comes back after."""

from threadpoolctl import ThreadpoolController

from ffplanner.planner import plan
from tests.factories import serial_task


def _blas_threads() -> set[int]:
    return {lib["num_threads"] for lib in ThreadpoolController().info() if lib["user_api"] == "blas"}


def test_plan_runs_on_one_blas_thread_and_restores_the_setting():
    controller = ThreadpoolController()
    with controller.limit(limits=2, user_api="blas"):
        before = _blas_threads()
        seen: list[set[int]] = []
        result = plan(serial_task(nodes=20, tol=0), callback=lambda it: seen.append(_blas_threads()))
        after = _blas_threads()
    assert result.converged
    assert seen and all(s == {1} for s in seen)
    assert after == before == {2}
