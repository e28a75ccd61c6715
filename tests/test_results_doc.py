"""How ``make results`` judges FT-RASMC against the baselines, phase by phase (``results_doc.ft_phase_wins``)."""

from __future__ import annotations

from typing import Any

from rasmc_offboard.lab.results_doc import ft_phase_wins, ft_verdict


def _run(controller: str, **phases: tuple[float | None, float | None]) -> dict[str, Any]:
    return {"controller": controller,
            "phases": {p: {"pos_err_max_m": mx, "pos_err_rms_m": rms} for p, (mx, rms) in phases.items()}}


def test_a_phase_is_won_only_when_max_and_rms_are_both_below_every_baseline() -> None:
    runs = [_run("ftrasmc", a=(0.10, 0.05), b=(0.10, 0.05), c=(0.10, 0.05)),
            _run("lqr", a=(0.20, 0.06), b=(0.09, 0.06), c=(0.20, 0.04)),
            _run("adrc", a=(0.11, 0.051), b=(0.30, 0.30), c=(0.30, 0.30)),
            _run("rasmc", a=(0.01, 0.01), b=(0.01, 0.01), c=(0.01, 0.01))]  # the paper's law is no baseline
    assert ft_phase_wins(runs) == (1, 0, 3)


def test_a_difference_under_a_millimetre_is_a_tie_and_a_crash_loses() -> None:
    runs = [_run("ftrasmc", start=(0.4778, 0.14), track=(None, None), hold=(0.05, 0.02)),
            _run("lqr", start=(0.4775, 0.17), track=(0.06, 0.03), hold=(0.04, 0.01)),
            _run("pid", start=(0.49, 0.39), track=(None, None), hold=(0.3, 0.2))]
    assert ft_phase_wins(runs) == (0, 1, 3)
    assert ft_verdict(runs) == ("lower max and RMS than every baseline in 0 of 3 phases "
                                "(and within 1 mm of the best in 1 more)")
