"""Build once: the main job builds the study's plant, trim, scenario and judging once and
hands them down to the validation, the campaign and the run folder; a design is built again
only for a campaign that plans its shots otherwise than the validation did.

Every construction is counted where it happens (each module's binding of the builder, and
the plant catalogue's ``build``); the expected counts are worked out by hand from the job's
scenarios below."""

from __future__ import annotations

import dataclasses
import sys
from collections import Counter
from typing import Any, Callable

import pytest

from recoilctl.base import executors
from recoilctl.design import rebuild as _rebuild_function
from recoilctl.job import pipeline, run_folder
from recoilctl.ocp.plants import catalog
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.study import build, load_study
from recoilctl.validate.shot_plan import ShotPlan

SHORT = ("scenario.t_end=1.5", "scenario.shots=[0.5]", "controller.kind=lqr")
DESIGNS = ("study-lqr", "lqr")
"""Two designs whose kinds have C code (the run folder rebuilds each for it)."""
SAMPLES = 4


def _everywhere(monkeypatch: pytest.MonkeyPatch, original: Callable[..., Any], key: str,
                counts: Counter) -> None:
    """Count every call of ``original``, through whichever module's name it is called."""
    def counted(*args: Any, **kwargs: Any) -> Any:
        counts[key] += 1
        return original(*args, **kwargs)

    for module in list(sys.modules.values()):
        if not getattr(module, "__name__", "").startswith("recoilctl"):
            continue
        for name, value in list(vars(module).items()):
            if value is original:
                monkeypatch.setattr(module, name, counted)


@pytest.fixture
def counts(monkeypatch: pytest.MonkeyPatch) -> Counter:
    """Constructions counted from here on: plant models, trims, scenarios, judgings, designs
    built for a shot plan and designs rebuilt from a gain table (the job's and the writer's
    modules are imported above, so that every binding of a builder is already there)."""
    found: Counter = Counter()
    for model, entry in list(catalog.PLANTS.items()):
        def plant(params: Any, _build: Callable[[Any], Any] = entry.build) -> Any:
            found["plant"] += 1
            return _build(params)
        monkeypatch.setitem(catalog.PLANTS, model, dataclasses.replace(entry, build=plant))
    _everywhere(monkeypatch, operating_point, "trim", found)
    _everywhere(monkeypatch, build.build_scenario, "scenario", found)
    _everywhere(monkeypatch, build.build_judging, "judging", found)
    _everywhere(monkeypatch, _rebuild_function, "rebuild", found)
    planned = ShotPlan.build

    def design(plan: ShotPlan, factory: Any) -> Any:
        found["design"] += 1
        return planned(plan, factory)
    monkeypatch.setattr(ShotPlan, "build", design)
    # The run folder's writer then runs in this process, where its builds are counted.
    monkeypatch.setattr(executors, "default_workers", lambda: 1)
    return found


def _validation_builds(result: pipeline.RunResult) -> int:
    """Designs the validation builds, by hand: per design the single shot, each trigger
    delay other than the single shot's own (0 ms), the burst, and each burst the firing
    search flies."""
    jitters = [ms for ms in pipeline.QUICK["jitters_ms"] if ms != 0.0]
    return sum(1 + len(jitters) + 1 + len(d.firing.evaluations)
               for d in result.designs.values())


@pytest.mark.parametrize("settings, replanned", [
    # The default latency spread (0 to 2 ms): the campaign plans a 2 ms jitter the
    # validation's single shot did not, so each design is built again for it.
    ((), len(DESIGNS)),
    # No spread of the trigger: the campaign plans the single shot's plan, and flies the
    # designs as they were validated.
    (("campaign.defaults=false", 'campaign."plant.params.m"="±5 %"'), 0)])
def test_a_run_its_campaign_and_its_folder_build_the_studys_values_once(
        counts, tmp_path, settings, replanned):
    study = load_study(None, (*SHORT, *settings))
    counts.clear()  # the study's own validation builds a plant: not the job's
    result = pipeline.run(study, quick=True, designs=DESIGNS, campaign=SAMPLES)
    assert result.robustness is not None and set(result.robustness.designs) == set(DESIGNS)
    run = dict(counts)
    counts.clear()
    run_folder.write_run(result, tmp_path / "run")
    assert (tmp_path / "run" / "code" / "lqr.c").is_file()
    # Each design is rebuilt from its gain table to check that the campaign can fly it,
    # once in the (serial) campaign's flights, and once for its C code.
    assert run == {"plant": 1, "trim": 1, "scenario": 1, "judging": 1,
                   "design": _validation_builds(result) + replanned,
                   "rebuild": 2 * len(DESIGNS)}
    assert dict(counts) == {"rebuild": len(DESIGNS)}
