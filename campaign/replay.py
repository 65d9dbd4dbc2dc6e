"""``tandem campaign SPEC --replay SEED``: one trial as a full recorded deployment.

The trial's scenario (its sampled faults as ``[[world.faults]]``) is written to the output
folder and run with ``tandem up --scenario FILE --exit-on-goal``, which records the MCAP
there for ``tandem replay`` (Rerun).
"""

from __future__ import annotations

from pathlib import Path

from campaign.sample import sample_trial
from campaign.spec import CampaignSpec
from campaign.toml_out import dumps
from common.config import scenario_to_dict


def write_trial_scenario(spec: CampaignSpec, campaign_seed: int, seed: int, out: Path) -> Path:
    """The scenario TOML of trial ``seed``, in ``out``; returns its path."""
    trial = sample_trial(spec, campaign_seed, seed)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{trial.scenario.name}.toml"
    head = (
        f"# {trial.scenario.description} Written by tandem campaign --replay;\n"
        f"# plan ends at {trial.plan_end_s:.2f} s. Units and fields: common/config.py.\n"
    )
    path.write_text(head + dumps(scenario_to_dict(trial.scenario)))
    return path


def replay(spec: CampaignSpec, campaign_seed: int, seed: int, out: Path, extra: list[str]) -> int:
    """Write trial ``seed``'s scenario and run it as a deployment (``tandem up``)."""
    from services.launcher import up  # the deployment only when replaying

    path = write_trial_scenario(spec, campaign_seed, seed, out)
    print(f"campaign: trial {seed} -> {path}; tandem up --scenario {path} --exit-on-goal")
    return int(up.main(["--scenario", str(path), "--exit-on-goal", "--out", str(out), *extra]))
