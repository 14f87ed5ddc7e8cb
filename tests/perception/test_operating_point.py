"""The segmenter's operating point: recorded in its checkpoint, taken by `--agent policy` by
default (an explicit option wins), chosen by benchmarks/segmenter_operating_point.py."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch

from benchmark_scripts import ROOT, load
from test_results_provenance import shell_paths
from xgx.agents.registry import make_agent
from xgx.exploit.evidence import EvidenceConfig
from xgx.perception.model import ModelConfig, RedNetLite
from xgx.perception.segmenter import (
    LABEL_DEFAULTS,
    OPERATING_POINT_SETTINGS,
    LearnedSegmenter,
    check_operating_point,
    read_operating_point,
    write_operating_point,
)
from xgx.policy.objectnav_net import PolicyConfig, build_objectnav_policy
from xgx.runtime.navigator import RobotSpec
from xgx.task.camera import camera_preset
from xgx.utils.checkpoint import CheckpointError
from xgx.utils.hashing import file_sha256

sweep = load("segmenter_operating_point")

POINT = {
    "threshold": 0.8,
    "min_component_pixels": 16,
    "goal_evidence": False,
    "confirm_frames": 3,
    "confirm_probability": 0.95,
    "verify_steps": 4,
    "goal_erode_px": 2,
    "chosen_on": {"dataset": "data/x.json.gz", "dataset_sha256": "ab" * 32, "episodes": 4},
    "criterion": "success, then SPL",
    "command": "python benchmarks/segmenter_operating_point.py",
    "success": 0.75,
    "spl": 0.5,
}


def tiny_segmenter(path: Path) -> Path:
    """A 32x32 segmenter checkpoint as `export_model` writes one (random weights, no frames)."""
    torch.manual_seed(0)
    model = RedNetLite(ModelConfig(widths=(8, 16, 16), groups=4))
    frames = {"split": "train", "houses": 3, "first_house": None, "width": 32, "height": 32}
    config = {"model": {"widths": [8, 16, 16], "groups": 4}, "frames": frames}
    torch.save({"version": "test", "config": config, "model": model.state_dict(), "step": 1}, path)
    return path


@pytest.fixture
def seg(tmp_path: Path) -> Path:
    return tiny_segmenter(tmp_path / "seg.pt")


@pytest.fixture(scope="module")
def robot() -> RobotSpec:
    return RobotSpec(camera_preset("32x32"))


@pytest.fixture(scope="module")
def policy() -> Any:
    torch.manual_seed(0)
    return build_objectnav_policy(PolicyConfig(image_hw=(32, 32)))


def test_write_and_read_leave_the_weights_bit_identical(seg: Path) -> None:
    before = torch.load(seg, map_location="cpu", weights_only=False)
    assert read_operating_point(seg) is None
    write_operating_point(seg, POINT)
    assert read_operating_point(seg) == POINT
    after = torch.load(seg, map_location="cpu", weights_only=False)
    assert set(after) == {*before, "operating_point"}
    assert after["model"].keys() == before["model"].keys()
    for k, tensor in before["model"].items():
        assert after["model"][k].dtype == tensor.dtype
        assert after["model"][k].numpy().tobytes() == tensor.numpy().tobytes(), k
    assert {k: after[k] for k in before if k != "model"} == {
        k: v for k, v in before.items() if k != "model"
    }
    # a second write replaces the first; nothing is left beside the file
    write_operating_point(seg, {**POINT, "threshold": 0.6})
    assert read_operating_point(seg) == {**POINT, "threshold": 0.6}
    assert sorted(p.name for p in seg.parent.iterdir()) == ["seg.pt"]
    # a malformed point is refused before anything is written
    sha = file_sha256(seg)
    for bad in (
        {k: v for k, v in POINT.items() if k != "confirm_frames"},
        {k: v for k, v in POINT.items() if k != "command"},
        {**POINT, "threshold": 1.5},
        {**POINT, "confirm_probability": 1.0},
        {**POINT, "confirm_frames": True},
        {**POINT, "goal_evidence": "yes"},
        {**POINT, "verify_steps": -1},
    ):
        with pytest.raises(ValueError):
            write_operating_point(seg, bad)
    assert file_sha256(seg) == sha


def test_a_point_recorded_before_the_nearer_look_existed_runs_without_one(seg: Path) -> None:
    state = torch.load(seg, map_location="cpu", weights_only=False)
    older = {k: v for k, v in POINT.items() if k != "verify_steps"}
    torch.save({**state, "operating_point": older}, seg)
    assert read_operating_point(seg) == {**older, "verify_steps": 0}


def test_a_malformed_recorded_point_is_one_line(seg: Path) -> None:
    state = torch.load(seg, map_location="cpu", weights_only=False)
    torch.save({**state, "operating_point": {**POINT, "min_component_pixels": -1}}, seg)
    with pytest.raises(CheckpointError, match="min_component_pixels must be >= 0"):
        read_operating_point(seg)
    with pytest.raises(CheckpointError, match="operating point"):
        LearnedSegmenter.from_checkpoint(seg)


def test_without_an_operating_point_the_agent_runs_as_before(
    seg: Path, robot: RobotSpec, policy: Any
) -> None:
    loaded = LearnedSegmenter.from_checkpoint(seg)
    assert (loaded.threshold, loaded.min_component_pixels) == (0.5, 0)
    assert LABEL_DEFAULTS == {"threshold": 0.5, "min_component_pixels": 0}
    assert loaded.operating_point is None
    agent: Any = make_agent("policy", robot, policy=policy, exploit=True, segmenter=str(seg))
    assert (agent.segmenter.threshold, agent.segmenter.min_component_pixels) == (0.5, 0)
    assert agent.evidence.cfg == EvidenceConfig()  # every field, not only the swept ones
    evidence = EvidenceConfig()
    assert agent.operating_point == {
        "threshold": 0.5,
        "min_component_pixels": 0,
        "goal_evidence": evidence.goal_evidence,
        "confirm_frames": evidence.confirm_frames,
        "confirm_probability": evidence.confirm_probability,
        "verify_steps": evidence.verify_steps,
        "goal_erode_px": 0,
        "from": dict.fromkeys(OPERATING_POINT_SETTINGS, "default"),
        "goal_erode_frame_px": 0,
    }
    # the ground truth: no operating point to speak of
    gt: Any = make_agent("policy", robot, policy=policy, exploit=True)
    assert gt.operating_point is None and gt.evidence.cfg == EvidenceConfig()


def test_the_agent_takes_the_recorded_point_and_an_option_wins(
    seg: Path, robot: RobotSpec, policy: Any
) -> None:
    write_operating_point(seg, POINT)
    agent: Any = make_agent("policy", robot, policy=policy, exploit=True, segmenter=str(seg))
    assert (agent.segmenter.threshold, agent.segmenter.min_component_pixels) == (0.8, 16)
    cfg = agent.evidence.cfg
    assert (cfg.goal_evidence, cfg.confirm_frames, cfg.confirm_probability) == (False, 3, 0.95)
    assert cfg.verify_steps == 4
    assert dataclasses.replace(
        cfg, goal_evidence=True, confirm_frames=2, confirm_probability=0.9, verify_steps=0
    ) == (EvidenceConfig())  # the settings the point does not fix keep their defaults
    assert agent.operating_point["from"] == dict.fromkeys(OPERATING_POINT_SETTINGS, "checkpoint")
    # options as `xgx eval --agent-option` gives them: text, typed by the factory
    given: Any = make_agent(
        "policy", robot, policy=policy, exploit=True, segmenter=str(seg),
        threshold="0.6", confirm_frames="1", goal_evidence="true",
    )  # fmt: skip
    assert (given.segmenter.threshold, given.segmenter.min_component_pixels) == (0.6, 16)
    cfg = given.evidence.cfg
    assert (cfg.goal_evidence, cfg.confirm_frames, cfg.confirm_probability) == (True, 1, 0.95)
    assert given.operating_point["from"] == {
        "threshold": "option",
        "min_component_pixels": "checkpoint",
        "goal_evidence": "option",
        "confirm_frames": "option",
        "confirm_probability": "checkpoint",
        "verify_steps": "checkpoint",
        "goal_erode_px": "checkpoint",
    }
    # 'none' is the default too: the checkpoint's
    none: Any = make_agent(
        "policy", robot, policy=policy, exploit=True, segmenter=str(seg), threshold="none"
    )
    assert none.segmenter.threshold == 0.8


def test_the_last_mile_agent_takes_the_recorded_point_too(seg: Path, robot: RobotSpec) -> None:
    # `--agent exploit_lastmile_learned` (the last-mile benchmark with learned masks) runs at
    # the same operating point as `--agent policy`: the checkpoint's, an option winning
    assert make_agent("exploit_lastmile_learned", robot, checkpoint=str(seg)).operating_point == {
        "threshold": 0.5,
        "min_component_pixels": 0,
        **{k: getattr(EvidenceConfig(), k) for k in OPERATING_POINT_SETTINGS[2:6]},
        "goal_erode_px": 0,
        "from": dict.fromkeys(OPERATING_POINT_SETTINGS, "default"),
        "goal_erode_frame_px": 0,
    }
    write_operating_point(seg, POINT)
    agent: Any = make_agent("exploit_lastmile_learned", robot, checkpoint=str(seg))
    assert (agent.segmenter.threshold, agent.segmenter.min_component_pixels) == (0.8, 16)
    cfg = agent.evidence.cfg
    assert (cfg.goal_evidence, cfg.confirm_frames, cfg.confirm_probability) == (False, 3, 0.95)
    assert cfg.verify_steps == 4
    assert agent.operating_point["from"] == dict.fromkeys(OPERATING_POINT_SETTINGS, "checkpoint")
    given: Any = make_agent(
        "exploit_lastmile_learned", robot, checkpoint=str(seg),
        min_component_pixels="4", confirm_probability="0.9", delta_m="2.0",
    )  # fmt: skip
    assert (given.segmenter.threshold, given.segmenter.min_component_pixels) == (0.8, 4)
    cfg = given.evidence.cfg
    assert (cfg.goal_evidence, cfg.confirm_frames, cfg.confirm_probability) == (False, 3, 0.9)
    assert given.switch.cfg.delta_m == 2.0  # the module's own options still reach it
    assert [k for k, v in given.operating_point["from"].items() if v == "option"] == [
        "min_component_pixels",
        "confirm_probability",
    ]


@pytest.mark.parametrize("agent_name", ["policy", "exploit_lastmile_learned"])
def test_a_recorded_erosion_counts_the_segmenters_pixels(
    seg: Path, policy: Any, agent_name: str
) -> None:
    """The point's `goal_erode_px` counts the segmenter's pixels (32 wide here): on frames twice
    as wide the exploit module erodes twice as many (rounded), while an erosion given as an
    option is the module's own, in frame pixels, as `ExploitConfig` has it."""
    write_operating_point(seg, POINT)  # goal_erode_px 2

    def agent(camera: str, **options: Any) -> Any:
        spec = RobotSpec(camera_preset(camera))
        if agent_name == "policy":
            return make_agent(
                "policy", spec, policy=policy, exploit=True, segmenter=str(seg), **options
            )
        return make_agent(agent_name, spec, checkpoint=str(seg), **options)

    for camera, frame_px in [("32x32", 2), ("64x48", 4), ("40x30", 3), ("80x60", 5)]:
        a = agent(camera)
        assert a.exploit.cfg.goal_erode_px == frame_px, camera
        assert (a.operating_point["goal_erode_px"], a.operating_point["goal_erode_frame_px"]) == (
            2,
            frame_px,
        )
    given = agent("64x48", goal_erode_px="1")
    assert given.exploit.cfg.goal_erode_px == 1
    assert given.operating_point["from"]["goal_erode_px"] == "option"
    assert given.operating_point["goal_erode_frame_px"] == 1


def make_constant() -> Any:
    """A `module:factory` segmenter (labels only) for `load_segmenter`."""

    class Constant:
        def predict(self, rgb: np.ndarray, depth: np.ndarray) -> np.ndarray:
            return np.zeros(rgb.shape[:2], np.int32)

    return Constant()


def test_an_external_segmenter_has_no_checkpoint_so_the_defaults(
    robot: RobotSpec, policy: Any
) -> None:
    spec = "test_operating_point:make_constant"
    agent: Any = make_agent("policy", robot, policy=policy, exploit=True, segmenter=spec)
    assert agent.evidence.cfg == EvidenceConfig()
    point = agent.operating_point
    assert point["threshold"] is None and point["min_component_pixels"] is None
    assert point["from"]["threshold"] == "not applicable"
    assert point["from"]["confirm_frames"] == "default"
    given: Any = make_agent(
        "policy", robot, policy=policy, exploit=True, segmenter=spec, confirm_frames=4
    )
    assert given.evidence.cfg.confirm_frames == 4


# ------------------------------------------------------------------ the sweep


def test_the_grid_starts_at_todays_defaults_and_runs_no_agent_twice() -> None:
    points = sweep.grid()
    assert tuple(f.name for f in dataclasses.fields(sweep.Point)) == OPERATING_POINT_SETTINGS
    evidence = EvidenceConfig()
    assert points[0] == sweep.Point(
        0.5, 0, True, evidence.confirm_frames, evidence.confirm_probability, 0, 0
    )
    assert {p.goal_erode_px for p in points} == {0}  # the first stage: the module's default
    assert {p.verify_steps for p in points} == {0}  # and no nearer look
    assert 12 <= len(points) <= 24 and len(points) == 18
    assert len({p.name for p in points}) == len(points)

    def behaviour(p: Any) -> tuple[Any, ...]:  # the settings the agent acts on
        if p.goal_evidence:  # the labels are not read with the evidence
            return (True, p.confirm_frames, p.confirm_probability)
        return (False, p.threshold, p.min_component_pixels)

    assert len({behaviour(p) for p in points}) == len(points)


def test_each_point_gives_every_setting_explicitly() -> None:
    setup = sweep.Setup(segmenter="s.pt", policy="p.pt", dataset="d.json.gz", jobs=2)
    point = sweep.Point(0.7, 32, False, 2, 0.9, 0, 1)
    argv = sweep.eval_argv(point, setup)
    options = argv[argv.index("--agent-option") + 1 : argv.index("--dataset")]
    assert options == [
        "checkpoint=p.pt", "exploit=true", "segmenter=s.pt", "threshold=0.7",
        "min_component_pixels=32", "goal_evidence=false", "confirm_frames=2",
        "confirm_probability=0.9", "verify_steps=0", "goal_erode_px=1",
    ]  # fmt: skip
    assert {"--resume", "--no-progress"} <= set(argv)
    assert argv[argv.index("--out-dir") + 1] == f"{sweep.RUNS}/labels_t0.7_min32_erode1"
    assert argv[argv.index("--jobs") + 1] == "2" and "--episodes" not in argv


def fake_summary(success: float, spl: float, wrong: int, n: int = 100) -> dict[str, Any]:
    return {
        "episodes": n,
        "success": success,
        "success_ci95": [success - 0.1, success + 0.1],
        "spl": spl,
        "spl_ci95": [spl - 0.05, spl + 0.05],
        "failures": {"stopped_at_wrong_object": wrong, "timeout": 3} if wrong else {"timeout": 3},
        "out_dir": "runs/x",
    }


def fake_runner(table: dict[str, dict[str, Any]], calls: list[list[str]]) -> Any:
    def run(argv: list[str]) -> dict[str, Any]:
        calls.append(argv)
        return table[Path(argv[argv.index("--out-dir") + 1]).name]

    return run


def test_the_sweep_chooses_success_then_spl_and_breaks_ties(seg: Path) -> None:
    points = sweep.grid()[:5]
    names = [p.name for p in points]
    chosen_on = {"dataset": "d.json.gz", "dataset_sha256": "0" * 64, "episodes": 100}

    def run(values: list[tuple[float, float, int]]) -> dict[str, Any]:
        table = {n: fake_summary(*v) for n, v in zip(names, values, strict=True)}
        calls: list[list[str]] = []
        runner = fake_runner(table, calls)
        out = sweep.sweep(points, sweep.Setup(), chosen_on, "cmd", runner, erosions=(), verifies=())
        assert len(calls) == len(points)
        return out

    # success first, SPL only between equal success
    report = run([(0.80, 0.60, 0), (0.85, 0.40, 5), (0.85, 0.45, 9), (0.70, 0.70, 0), (0.1, 0, 1)])
    assert report["chosen"] == names[2]
    # exact ties: fewer stops at a wrong object, then the earlier point
    assert (
        run([(0.8, 0.5, 4), (0.8, 0.5, 2), (0.8, 0.5, 2), (0.5, 0.4, 0), (0, 0, 0)])["chosen"]
        == names[1]
    )
    report = run([(0.8, 0.5, 2), (0.8, 0.5, 2), (0.7, 0.5, 0), (0, 0, 0), (0, 0, 0)])
    assert report["chosen"] == names[0] == sweep.today().name  # a tie keeps today's defaults
    # the JSON: every point with its intervals, the criterion, the point to record
    rows = {r["name"]: r for r in report["points"]}
    assert list(rows) == names
    row = rows[names[0]]
    assert (row["success"], row["success_ci95"], row["spl"], row["spl_ci95"]) == (
        0.8, [0.8 - 0.1, 0.8 + 0.1], 0.5, [0.5 - 0.05, 0.5 + 0.05],
    )  # fmt: skip
    assert row["stopped_at_wrong_object"] == 2 and row["stopped_at_wrong_object_rate"] == 0.02
    lo, hi = row["stopped_at_wrong_object_rate_ci95"]
    assert 0 < lo < 0.02 < hi < 0.1
    assert rows[names[2]]["stopped_at_wrong_object"] == 0  # none in the failures
    assert report["criterion"] == "success, then SPL" and report["chosen_on"] == chosen_on
    point = check_operating_point(report["operating_point"])
    assert {k: point[k] for k in OPERATING_POINT_SETTINGS} == sweep.today().settings()
    assert (point["success"], point["spl"], point["command"]) == (0.8, 0.5, "cmd")
    assert point["results"] == sweep.OUT and point["chosen_on"] == chosen_on
    # what --write records is what the agent then takes
    write_operating_point(seg, report["operating_point"])
    assert read_operating_point(seg) == report["operating_point"]
    assert sweep.json.loads(sweep.json.dumps(report)) == report  # plain JSON
    # an evaluation that ran fewer episodes than asked stops the sweep
    short = {n: fake_summary(0.5, 0.5, 0, n=99) for n in names}
    with pytest.raises(RuntimeError, match="99 episodes evaluated, 100 asked"):
        runner = fake_runner(short, [])
        sweep.sweep(points, sweep.Setup(), chosen_on, "cmd", runner, erosions=(), verifies=())


def test_the_second_stage_erodes_the_first_stages_best(seg: Path) -> None:
    """The best point of the grid again at each other `goal_erode_px`; the choice is over all
    points, an exact tie kept by the earlier one (the first stage's)."""
    points = sweep.grid()[:3]
    chosen_on = {"dataset": "d.json.gz", "dataset_sha256": "0" * 64, "episodes": 100}
    best = points[1]
    eroded = [dataclasses.replace(best, goal_erode_px=e) for e in (1, 2, 3)]
    names = [p.name for p in [*points, *eroded]]
    assert names[3:] == [f"{best.name}_erode{e}" for e in (1, 2, 3)]

    def run(values: list[tuple[float, float, int]]) -> tuple[dict[str, Any], list[str]]:
        table = {n: fake_summary(*v) for n, v in zip(names, values, strict=True)}
        calls: list[list[str]] = []
        runner = fake_runner(table, calls)
        out = sweep.sweep(points, sweep.Setup(), chosen_on, "cmd", runner, verifies=())
        return out, [Path(c[c.index("--out-dir") + 1]).name for c in calls]

    first = [(0.7, 0.4, 3), (0.8, 0.4, 3), (0.6, 0.5, 0)]
    report, ran = run([*first, (0.85, 0.45, 3), (0.9, 0.4, 1), (0.9, 0.4, 1)])
    assert ran == names  # the grid, then only its best eroded
    assert report["chosen"] == names[4]  # erosion 2; 3 ties with it and comes later
    assert report["grid"]["then_at_the_best"] == {"point": best.name, "goal_erode_px": [0, 1, 2, 3]}
    point = report["operating_point"]
    assert point["goal_erode_px"] == 2 and point["confirm_frames"] == best.confirm_frames
    write_operating_point(seg, point)
    assert read_operating_point(seg) == point
    # no erosion better than none: the first stage's best is kept
    report, _ = run([*first, (0.8, 0.4, 3), (0.7, 0.4, 3), (0.5, 0.4, 3)])
    assert report["chosen"] == best.name and report["operating_point"]["goal_erode_px"] == 0


def test_the_third_stage_looks_nearer_then_the_evidence_again(seg: Path) -> None:
    """The best evidence point (after erosion) at each `verify_steps`; if a look wins, the
    evidence settings that confirm more strictly again at that look and erosion; the choice is
    over all. A labels point gets no look (it reads no evidence)."""
    points = sweep.grid()[:3]  # today's (f2 p0.9), evidence f1 p0.8, f1 p0.9
    chosen_on = {"dataset": "d.json.gz", "dataset_sha256": "0" * 64, "episodes": 100}
    best = points[0]
    looks = [dataclasses.replace(best, verify_steps=v) for v in (5, 10, 20)]
    again = sweep.stricter(sweep.evidence_grid(looks[1]), looks[1])
    assert [(p.confirm_frames, p.confirm_probability) for p in again] == [
        (2, 0.97), (3, 0.9), (3, 0.97), (4, 0.9), (4, 0.97),
    ]  # fmt: skip
    names = [p.name for p in [*points, *looks, *again]]
    assert names[3:6] == [f"{best.name}_verify{v}" for v in (5, 10, 20)]
    assert len(set(names)) == len(names)
    first = [(0.8, 0.4, 3), (0.7, 0.4, 3), (0.6, 0.5, 0)]
    table = {n: fake_summary(0.5, 0.3, 0) for n in names}
    table.update({n: fake_summary(*v) for n, v in zip(names, first, strict=False)})
    table.update({names[3]: fake_summary(0.85, 0.4, 1), names[4]: fake_summary(0.9, 0.4, 1)})
    table[again[-1].name] = fake_summary(0.95, 0.5, 0)  # f4 p0.97 at the look of 10 steps
    calls: list[list[str]] = []
    report = sweep.sweep(
        points, sweep.Setup(), chosen_on, "cmd", fake_runner(table, calls), erosions=()
    )
    ran = [Path(c[c.index("--out-dir") + 1]).name for c in calls]
    assert ran == names  # the grid, the looks at its best, the evidence at the best look
    assert report["chosen"] == again[-1].name == "evidence_f4_p0.97_verify10"
    assert report["grid"]["then_verify_steps"] == {
        "point": best.name,
        "verify_steps": list(sweep.VERIFY_STEPS),
    }
    assert report["grid"]["then_evidence_again"]["verify_steps"] == 10
    assert report["grid"]["then_evidence_again"]["points"] == [p.name for p in again]
    point = report["operating_point"]
    assert (point["verify_steps"], point["confirm_frames"], point["confirm_probability"]) == (
        10, 4, 0.97,
    )  # fmt: skip
    write_operating_point(seg, point)
    assert read_operating_point(seg) == point
    # no look better than none: no fourth stage, the best is kept
    table.update({n: fake_summary(0.5, 0.3, 0) for n in names[3:6]})
    calls.clear()
    report = sweep.sweep(
        points, sweep.Setup(), chosen_on, "cmd", fake_runner(table, calls), erosions=()
    )
    assert len(calls) == 6 and report["chosen"] == best.name
    assert "then_evidence_again" not in report["grid"]
    # a labels point is best: no look at all
    labels = [p for p in sweep.grid() if not p.goal_evidence][:1]
    table[labels[0].name] = fake_summary(0.9, 0.5, 0)
    calls.clear()
    report = sweep.sweep(
        labels, sweep.Setup(), chosen_on, "cmd", fake_runner(table, calls), erosions=()
    )
    assert len(calls) == 1 and "then_verify_steps" not in report["grid"]


def test_the_confirmation_decides_between_the_points_tied_on_success(seg: Path) -> None:
    """The points with the best success again on the confirmation's episodes, the choice among
    them over both sets (pooled counts and SPL); one best point: no confirmation."""
    points = sweep.grid()[:4]
    names = [p.name for p in points]
    chosen_on = {"dataset": "d.json.gz", "dataset_sha256": "0" * 64, "episodes": 100}
    confirm_on = {"dataset": "c.json.gz", "dataset_sha256": "1" * 64, "episodes": 300}
    confirm = dataclasses.replace(sweep.Setup(), dataset="c.json.gz", runs="r/confirm")
    first = {n: fake_summary(*v) for n, v in zip(names, [
        (0.93, 0.43, 0), (0.90, 0.50, 0), (0.93, 0.44, 0), (0.93, 0.42, 1),
    ], strict=True)}  # fmt: skip
    second = {
        names[0]: fake_summary(0.90, 0.41, 3, n=300),
        names[2]: fake_summary(0.89, 0.45, 2, n=300),  # the best at 100, not over 400
        names[3]: fake_summary(0.91, 0.40, 1, n=300),
    }
    calls: list[list[str]] = []

    def run(argv: list[str]) -> dict[str, Any]:
        calls.append(argv)
        out = Path(argv[argv.index("--out-dir") + 1])
        return (second if out.parent.name == "confirm" else first)[out.name]

    report = sweep.sweep(
        points, sweep.Setup(), chosen_on, "cmd", run, erosions=(), verifies=(),
        confirm=confirm, confirm_on=confirm_on,
    )  # fmt: skip
    again = [c for c in calls if "c.json.gz" in c]
    assert [Path(c[c.index("--out-dir") + 1]).as_posix() for c in again] == [
        f"r/confirm/{names[i]}" for i in (0, 2, 3)
    ]  # the three at 0.93, not the one at 0.90
    conf = report["confirmation"]
    assert conf["finalists"] == [names[0], names[2], names[3]] and conf["on"] == confirm_on
    pooled = {r["name"]: r for r in conf["pooled"]}
    assert pooled[names[3]]["episodes"] == 400
    assert pooled[names[3]]["success"] == pytest.approx((93 + 273) / 400)
    assert pooled[names[2]]["success"] == pytest.approx((93 + 267) / 400)
    assert pooled[names[0]]["success"] == pytest.approx((93 + 270) / 400)
    assert pooled[names[3]]["spl"] == pytest.approx((100 * 0.42 + 300 * 0.40) / 400)
    assert pooled[names[3]]["stopped_at_wrong_object"] == 2
    assert report["chosen"] == conf["chosen"] == names[3]
    point = check_operating_point(report["operating_point"])
    assert {k: point[k] for k in OPERATING_POINT_SETTINGS} == points[3].settings()
    assert point["chosen_on"] == chosen_on and point["confirmed_on"] == confirm_on
    assert (point["episodes"], point["success"]) == (400, pooled[names[3]]["success"])
    write_operating_point(seg, report["operating_point"])
    assert read_operating_point(seg) == report["operating_point"]
    assert sweep.json.loads(sweep.json.dumps(report)) == report  # plain JSON
    # one point alone at the best success: nothing to confirm
    first[names[1]] = fake_summary(0.95, 0.3, 0)
    calls.clear()
    report = sweep.sweep(
        points, sweep.Setup(), chosen_on, "cmd", run, erosions=(), verifies=(),
        confirm=confirm, confirm_on=confirm_on,
    )  # fmt: skip
    assert len(calls) == 4 and "confirmation" not in report and report["chosen"] == names[1]
    assert "confirmed_on" not in report["operating_point"]


def test_pooling_two_episode_sets_is_the_summary_of_all_their_episodes() -> None:
    """`pool` from two summaries equals the metrics of the concatenated episodes."""
    from xgx.task import metrics

    rng = np.random.default_rng(0)
    point = sweep.grid()[0]

    def row(success: np.ndarray, spl: np.ndarray, wrong: int) -> dict[str, Any]:
        k, n = int(success.sum()), len(success)
        m, lo, hi = metrics.mean_ci95(spl.tolist())
        summary = {
            "episodes": n, "success": k / n, "success_ci95": list(metrics.wilson_ci95(k, n)[1:]),
            "spl": m, "spl_ci95": [lo, hi], "failures": {"stopped_at_wrong_object": wrong},
        }  # fmt: skip
        return sweep.row_of(point, summary)

    s1, s2 = rng.random(100) < 0.9, rng.random(300) < 0.85
    spl1, spl2 = np.where(s1, rng.random(100), 0.0), np.where(s2, rng.random(300), 0.0)
    pooled = sweep.pool(row(s1, spl1, 1), row(s2, spl2, 2))
    both_s, both_spl = np.concatenate([s1, s2]), np.concatenate([spl1, spl2])
    assert pooled["success"] == both_s.mean() and pooled["episodes"] == 400
    assert pooled["success_ci95"] == list(metrics.wilson_ci95(int(both_s.sum()), 400)[1:])
    m, lo, hi = metrics.mean_ci95(both_spl.tolist())
    assert pooled["spl"] == pytest.approx(m, abs=1e-12)
    assert pooled["spl_ci95"] == pytest.approx([lo, hi], abs=1e-12)
    assert pooled["stopped_at_wrong_object"] == 3 and pooled["name"] == point.name
    with pytest.raises(ValueError, match="not the same point"):
        sweep.pool(row(s1, spl1, 1), {**row(s2, spl2, 2), "name": "other"})


def test_the_agent_erodes_the_mask_as_its_point_says(
    seg: Path, robot: RobotSpec, policy: Any
) -> None:
    """`goal_erode_px` from the recorded point (an option wins); a point recorded before the
    setting existed reads as 0, what ran then; ground truth keeps the module's default."""
    write_operating_point(seg, POINT)
    agent: Any = make_agent("policy", robot, policy=policy, exploit=True, segmenter=str(seg))
    assert agent.exploit.cfg.goal_erode_px == 2 and agent.operating_point["goal_erode_px"] == 2
    given: Any = make_agent(
        "policy", robot, policy=policy, exploit=True, segmenter=str(seg), goal_erode_px="0"
    )
    assert given.exploit.cfg.goal_erode_px == 0
    assert given.operating_point["from"]["goal_erode_px"] == "option"
    lastmile: Any = make_agent("exploit_lastmile_learned", robot, checkpoint=str(seg))
    assert lastmile.exploit.cfg.goal_erode_px == 2
    gt: Any = make_agent("policy", robot, policy=policy, exploit=True)
    assert gt.exploit.cfg.goal_erode_px == 0
    state = torch.load(seg, map_location="cpu", weights_only=False)
    older = {k: v for k, v in POINT.items() if k != "goal_erode_px"}
    torch.save({**state, "operating_point": older}, seg)
    assert read_operating_point(seg) == {**older, "goal_erode_px": 0}
    with pytest.raises(ValueError, match="goal_erode_px must be >= 0"):
        write_operating_point(seg, {**POINT, "goal_erode_px": -1})


def test_the_episodes_are_held_out() -> None:
    houses = set(range(sweep.FIRST_HOUSE, sweep.FIRST_HOUSE + sweep.HOUSES))
    recipe = {
        "frames": {"split": "train", "houses": 500, "first_house": None},
        "val_frames": {"split": "val", "houses": 100, "first_house": None},
    }
    demos = {"demos": set(range(520))}
    assert sweep.held_out_problems(houses, recipe, demos) == []
    assert sweep.held_out_problems({3, 7}, recipe, demos) == [
        "the segmenter's frames came from houses 0-499",
        "demos uses houses [3, 7]",
    ]
    assert "not training houses" in sweep.held_out_problems({1_000_001}, recipe, {})[0]
    # the default file: 50 houses x 2 from FIRST_HOUSE, named after them
    cmd = sweep.dataset_command()
    assert cmd[cmd.index("--first-house") + 1] == str(sweep.FIRST_HOUSE)
    assert cmd[cmd.index("--split") + 1] == "train" and cmd[-1] == sweep.DATASET
    assert sweep.DATASET.endswith(f"_{sweep.HOUSES}x{sweep.EPISODES_PER_HOUSE}.json.gz")
    # the confirmation's: other training houses, named after them
    cmd = sweep.dataset_command(
        sweep.CONFIRM_DATASET, sweep.CONFIRM_FIRST_HOUSE, sweep.CONFIRM_HOUSES
    )
    assert cmd[cmd.index("--first-house") + 1] == str(sweep.CONFIRM_FIRST_HOUSE)
    assert cmd[-1] == sweep.CONFIRM_DATASET
    assert sweep.CONFIRM_DATASET.endswith(
        f"_{sweep.CONFIRM_HOUSES}x{sweep.EPISODES_PER_HOUSE}.json.gz"
    )
    confirm = set(
        range(sweep.CONFIRM_FIRST_HOUSE, sweep.CONFIRM_FIRST_HOUSE + sweep.CONFIRM_HOUSES)
    )
    assert not confirm & houses and sweep.held_out_problems(confirm, recipe, demos) == []


def test_the_results_file_is_the_one_segmenter_sh_names() -> None:
    script = (ROOT / "benchmarks" / "segmenter.sh").read_text()
    assert sweep.OUT == "results/objectnav/segmenter_operating_point.json"
    assert sweep.OUT in shell_paths(script)  # what tests/test_results_provenance.py reads
    stage = script[script.index("operating_point() {") :].split("}")[0]
    assert "segmenter_operating_point.py" in stage and f"--out {sweep.OUT}" in stage
    assert '--segmenter "$SEG"' in stage and "--write" in stage
    assert "operating-point) operating_point ;;" in script
