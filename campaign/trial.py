"""One trial, start to row: sample, run on the composition, score. A pure function of
(spec, campaign seed, trial seed); the engines call :func:`run_trial` unchanged.

The run is the closed-loop acceptance's (tests/test_closed_loop.py ``_run_to_goal``): the
goal is sent at tick 0 and the composition runs until the plan's last step ends plus the
spec's ``settle_s``.
"""

from __future__ import annotations

import math
import traceback
from dataclasses import dataclass

from campaign.outcome import Outcome, failures, score
from campaign.sample import Trial, sample_trial
from campaign.spec import CampaignSpec
from common.loop import Composition, TickRecord

Row = dict[str, float | int | str]
"""One line of ``trials.csv``: seeds, sampled parameters, outcome and metrics."""


@dataclass(frozen=True)
class TrialResult:
    row: Row
    margin_series: list[float]
    """Per tick, the smaller ZMP margin of the two robots, m (for the worst trials' plot)."""


def _exception_text(exc: BaseException) -> str:
    last = traceback.extract_tb(exc.__traceback__)[-1:] if exc.__traceback__ else []
    where = f" at {last[0].filename.rsplit('/', 1)[-1]}:{last[0].lineno}" if last else ""
    return f"{type(exc).__name__}: {exc}{where}".replace("\n", " ")


def run_scenario(trial: Trial, settle_s: float) -> tuple[list[TickRecord], str]:
    """Run a sampled trial's scenario; the records until the end (or an exception's text)."""
    records: list[TickRecord] = []
    try:
        scenario = trial.scenario
        comp = Composition(scenario)
        goal = scenario.world.goal
        assert goal is not None
        end = comp.send_goal((goal.x, goal.y, goal.yaw))
        ticks = math.ceil((end + settle_s) / scenario.model.T)
        for _ in range(ticks):
            records.append(comp.tick())
    except Exception as exc:
        return records, _exception_text(exc)
    return records, ""


def _outcome_columns(out: Outcome, classes: list[str]) -> Row:
    return {
        "success": int(not classes),
        "failures": ";".join(classes),
        "first_failure": classes[0] if classes else "",
        "goal_error_m": out.goal_error_m,
        "goal_error_rad": out.goal_error_rad,
        "zmp_in_support_1": out.zmp_in_support[0],
        "zmp_in_support_2": out.zmp_in_support[1],
        "zmp_margin_min_1": out.zmp_margin_min[0],
        "zmp_margin_min_2": out.zmp_margin_min[1],
        "collision_ticks": out.collision_ticks,
        "distance_error_max_m": out.distance_error_max,
        "fsm_states": ";".join(str(s) for s in out.fsm_states),
        "fsm_final_1": out.fsm_final[0],
        "fsm_final_2": out.fsm_final[1],
        "fsm_ticks_outside_1": out.fsm_ticks_outside_1,
        "ticks": out.ticks,
        "exception": out.exception,
    }


def run_trial(spec: CampaignSpec, campaign_seed: int, trial_seed: int) -> TrialResult:
    """Sample trial ``trial_seed`` of the campaign, run it and score it."""
    head: Row = {"campaign_seed": campaign_seed, "trial_seed": trial_seed}
    try:
        trial = sample_trial(spec, campaign_seed, trial_seed)
    except Exception as exc:  # no plannable room: a trial that could not run
        out = Outcome(exception=_exception_text(exc))
        return TrialResult({**head, **_outcome_columns(out, ["exception"])}, [])
    records, error = run_scenario(trial, spec.settle_s)
    out = score(trial.scenario, records, error)
    classes = failures(trial.scenario, out)
    row = {**head, **trial.params, **_outcome_columns(out, classes)}
    return TrialResult(row, out.margin_series)
