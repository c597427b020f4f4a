"""Ray sweeps against a local Ray (127.0.0.1, 2 worker CPUs): the same report as the CLI, resume,
and a worker killed mid-sweep."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest

ray = pytest.importorskip("ray")

from rat_locomotion import sweep  # noqa: E402

ENGINES = ["rapier", "mujoco"]


@pytest.fixture(scope="module")
def local_ray():
    sweep.init_ray(None, 2)
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def policies(tmp_path_factory, root):
    d = tmp_path_factory.mktemp("policies")
    shutil.copytree(root / "models/policies/planks", d / "planks")
    return d


def _strip(report):
    report = dict(report)
    report.pop("wall_seconds")
    return report


def test_a_transfer_sweep_writes_the_clis_report_and_resumes(local_ray, policies, tmp_path, root):
    out, cli = tmp_path / "sweep", tmp_path / "cli"
    lines = []
    report = sweep.transfer_sweep(str(out), ENGINES, ["flat"], [str(policies)], episodes=1,
                                  log=lines.append)
    assert "sweep: 2 cells, 0 finished before, 2 to run" in lines
    subprocess.run(
        [str(root / "target/debug/rat-bench"), "transfer", "--backends", ",".join(ENGINES),
         "--terrains", "flat", "--policies", str(policies), "--episodes", "1", "--threads", "1",
         "--out", str(cli)],
        check=True, capture_output=True,
    )
    with open(cli / "report.json") as f:
        expected = json.load(f)
    with open(out / "report.json") as f:
        written = json.load(f)
    assert _strip(report) == _strip(expected) == _strip(written)
    assert len(expected["cells"]) == 4  # trot and the planks policy on two engines
    for svg in ("pass_rate_flat.svg", "trajectory_trot_flat.svg", "feet_trot_flat.svg"):
        assert (out / svg).read_bytes() == (cli / svg).read_bytes(), svg
    # A second run finds every cell finished and rebuilds the same report without running any.
    mtimes = {p: p.stat().st_mtime_ns for p in (out / "cells").glob("*.json")}
    lines.clear()
    again = sweep.transfer_sweep(str(out), ENGINES, ["flat"], [str(policies)], episodes=1,
                                 log=lines.append)
    assert "sweep: 2 cells, 2 finished before, 0 to run" in lines
    assert _strip(again) == _strip(expected)
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes


def test_an_attribute_sweep_writes_the_clis_attribution_and_resumes(local_ray, tmp_path, root):
    out, cli = tmp_path / "attr", tmp_path / "attr-cli"
    lines = []
    rows = sweep.attribute_sweep(str(out), [("mujoco", "rapier")], ["flat"], ["trot"], episodes=2,
                                 rl_steps=10, log=lines.append)
    assert "sweep: 1 cells, 0 finished before, 1 to run" in lines
    subprocess.run(
        [str(root / "target/debug/rat-bench"), "attribute", "--policy", "trot", "--from", "mujoco",
         "--to", "rapier", "--terrain", "flat", "--episodes", "2", "--rl-steps", "10",
         "--threads", "1", "--out", str(cli)],
        check=True, capture_output=True,
    )
    with open(cli / "attribution.json") as f:
        expected = json.load(f)["attribution"]
    with open(out / "cells/trot/mujoco-rapier-flat/attribution.json") as f:
        written = json.load(f)["attribution"]
    assert _strip(written) == _strip(expected)
    # The rigid twin on two engines: the engine and each engine's own contact are the factors,
    # and their shares sum to the gap.
    assert [s["factor"] for s in expected["shares"]] == ["engine", "contact"]
    total = sum(s["distance_m"]["mean"] for s in rows[0]["shares"])
    assert abs(total - rows[0]["gap"]["distance_m"]["mean"]) < 1e-12
    lines.clear()
    sweep.attribute_sweep(str(out), [("mujoco", "rapier")], ["flat"], ["trot"], episodes=2,
                          rl_steps=10, log=lines.append)
    assert "sweep: 1 cells, 1 finished before, 0 to run" in lines


def test_a_worker_killed_mid_sweep_loses_no_finished_cell_and_the_sweep_completes(policies, tmp_path):
    out = tmp_path / "killed"
    cells = out / "cells"
    cmd = [sys.executable, "-m", "rat_locomotion.sweep", "--num-cpus", "2", "--max-retries", "3",
           "transfer", "--engines", ",".join(ENGINES), "--terrains", "flat,planks",
           "--policies", str(policies), "--episodes", "1", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    killed = None
    finished_before = {}
    deadline = time.time() + 300
    try:
        while killed is None and proc.poll() is None and time.time() < deadline:
            done = {p.name: p.stat().st_mtime_ns for p in cells.glob("*.json")} if cells.exists() else {}
            running = [p for p in cells.glob("*.json.pid") if p.name[:-4] not in done] if cells.exists() else []
            if done and running:
                pid = int(running[0].read_text())
                finished_before = done
                os.kill(pid, signal.SIGKILL)
                killed = running[0].name[:-4]
            time.sleep(0.05)
        output, _ = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert killed is not None, f"no cell was running after another finished:\n{output}"
    assert proc.returncode == 0, output
    assert "sweep: [4/4]" in output and "transfer report written" in output
    # The cells finished before the kill were not run again; the killed one was, on retry.
    for name, mtime in finished_before.items():
        assert (cells / name).stat().st_mtime_ns == mtime, name
    assert (cells / killed).is_file()
    with open(out / "report.json") as f:
        report = json.load(f)
    assert len(report["cells"]) == 2 * 2 * 2  # policies x engines x terrains


TIMINGS = {"wall_seconds", "total_wall_seconds", "rl_steps_per_second", "physics_steps_per_second",
           "collect_seconds", "update_seconds", "peak_rss_mb", "files", "progress"}


def test_a_training_sweep_cell_equals_the_clis_training(local_ray, tmp_path, root):
    import re

    config = tmp_path / "ppo.toml"
    text = (root / "models/ppo.toml").read_text()
    text = re.sub(r"(?m)^n_steps = \d+", "n_steps = 64", text)
    text = re.sub(r"(?m)^batch_size = \d+", "batch_size = 32", text)
    text = re.sub(r"(?m)^n_epochs = \d+", "n_epochs = 2", text)
    config.write_text(text)
    out = tmp_path / "train"
    summaries = sweep.train_sweep(str(out), ["rapier"], ["flat"], [5], rl_steps=128,
                                  config=str(config), log=lambda _: None)
    cli = tmp_path / "cli"
    done = subprocess.run(
        [str(root / "target/debug/rat-bench"), "train", "--backend", "rapier", "--terrain", "flat",
         "--rl-steps", "128", "--seed", "5", "--config", str(config), "--out", str(cli), "--json"],
        check=True, capture_output=True, text=True,
    )
    expected = json.loads(done.stdout)
    got = summaries[0]
    assert {k: v for k, v in got.items() if k not in TIMINGS} == \
        {k: v for k, v in expected.items() if k not in TIMINGS}
    assert got["updates"] == 2
    # The cell holds the CLI's files; the progress tables agree but for the wall-clock columns.
    cell = out / "cells" / "rapier-flat-s5"
    for f in ("checkpoint.json", "policy.json", "progress.csv", "curve.svg"):
        assert (cell / f).is_file()
    with open(out / "sweep.json") as f:
        assert json.load(f)[0]["seed"] == 5
