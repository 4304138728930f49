"""The paper study's scheduling: the order of the runs, figures drawn while runs go on,
worker processes — none of it may change a number or a pixel."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from taskspace.studies.paper import run_paper_study, study_plan
from taskspace.studies.paper_figures import figure_jobs, figure_names, write_figures
from taskspace.studies.paper_schedule import COST_FACTOR, estimated_cost, run_order

TINY = dict(l2_values=(5.0,), duration=0.3, hold=0.05, readings=("g_model",), stability_step=0.15)


def test_runs_go_in_the_order_the_figures_need_them_longest_first():
    study, specs = study_plan()  # the full study: 60 runs, nothing simulated
    jobs = figure_jobs(study, [s.key for s in specs])
    order = run_order(specs, jobs)
    assert sorted(s.key for s in order) == sorted(s.key for s in specs)
    first = {}
    for i, job in enumerate(jobs):
        for key in job.needs:
            first.setdefault(key, i)
    groups = [first.get(s.key, len(jobs)) for s in order]
    assert groups == sorted(groups)  # a figure's runs before those of later figures
    for a, b, ga, gb in zip(order, order[1:], groups, groups[1:], strict=False):
        if ga == gb:
            assert estimated_cost(a) >= estimated_cost(b)  # longest first within a group
    # Fig. 7 reads two runs only: they go first; the runs no figure reads go last
    assert {s.key for s in order[:2]} == jobs[2].needs and jobs[2].name.startswith("fig7")
    unread = [s for s, g in zip(order, groups, strict=True) if g == len(jobs)]
    assert unread == order[-len(unread) :]
    assert {(s.model, s.offset) for s in unread} == {
        (m, 0.01) for m in ("nominal", "eq10", "online")
    }


def test_estimated_cost_scales_with_periods_and_model():
    _, specs = study_plan(**TINY)
    exact = next(s for s in specs if s.model == "exact" and s.offset)
    assert estimated_cost(exact) == pytest.approx(350.0)  # 0.35 s / 1 ms
    assert estimated_cost(exact._replace(dt=5e-4)) == pytest.approx(700.0)
    online = exact._replace(model="online")
    assert estimated_cost(online) == pytest.approx(350.0 * COST_FACTOR["online"])
    assert estimated_cost(exact._replace(stability_step=0.2)) == pytest.approx(385.0)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_tiny")
    return out, run_paper_study(out, workers=2, **TINY)


@pytest.mark.slow
def test_two_workers_give_the_in_line_study(tiny, tmp_path):
    _, study = tiny
    inline = run_paper_study(tmp_path, workers=1, figures=False, **TINY)
    _, specs = study_plan(**TINY)
    assert list(study.outputs) == [s.key for s in specs] == list(inline.outputs)
    np.testing.assert_equal([tuple(r) for r in study.rows], [tuple(r) for r in inline.rows])
    assert study.verdicts == inline.verdicts
    for key, res in study.results.items():
        np.testing.assert_array_equal(res.error_norm, inline.results[key].error_norm)


@pytest.mark.slow
def test_figures_drawn_between_the_runs_are_the_files_drawn_after_them(tiny, tmp_path):
    out, study = tiny
    names = [n for l2 in study.settings["l2_values"] for n in figure_names(study, l2)]
    pngs = [f for f in study.files if f.suffix == ".png"]
    assert [f.name for f in pngs] == names  # in the report's order, whenever drawn
    again = write_figures(tmp_path, study)
    assert [f.name for f in again] == names
    for f in again:
        assert f.read_bytes() == (out / f.name).read_bytes(), f.name


class _Seen(dict):
    """A dict that records every key looked up."""

    def __init__(self, *args: object) -> None:
        super().__init__(*args)
        self.seen: set[str] = set()

    def __getitem__(self, key: str) -> object:
        self.seen.add(key)
        return super().__getitem__(key)

    def __contains__(self, key: object) -> bool:
        self.seen.add(str(key))
        return super().__contains__(key)

    def get(self, key: str, default: object = None) -> object:
        self.seen.add(key)
        return super().get(key, default)


@pytest.mark.slow
def test_each_figure_reads_exactly_the_runs_it_waits_for(tiny, tmp_path: Path):
    _, study = tiny
    for job in figure_jobs(study, study.outputs):
        results, outputs = _Seen(study.results), _Seen(study.outputs)
        job.draw(tmp_path, study._replace(results=results, outputs=outputs))
        read = (results.seen | outputs.seen) & study.outputs.keys()
        assert read == job.needs, job.name
