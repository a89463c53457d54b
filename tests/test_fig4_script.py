"""experiments/fig4.sh, the Fig. 4 sweep's driver, run with stand-ins for train.py: which runs
it skips, trains, resumes, tars and packs."""
import json
import os
import shutil
import subprocess
import sys
import tarfile

from hiker_jax import analysis

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = os.path.join(ROOT, "results", "h100-2026-12-12", "skill2")  # a run's metrics and config
POLICY = os.path.join(ROOT, "hiker_jax", "checkpoints", "hiker", "skill2")  # an exported policy
RUN = os.path.join("runs", "fig4", "skill2_mlp_seed{}")


def _fig4(env, *args, path_first=()):
    """bash experiments/fig4.sh ARGS in the current directory on the CPU backend: its stdout."""
    env = {**os.environ, "BACKEND": "mujoco", "OUT": "out", "EVAL_EPISODES": "0", **env,
           "PATH": os.pathsep.join([*path_first, os.path.dirname(sys.executable), os.environ["PATH"]])}
    done = subprocess.run(["bash", os.path.join(ROOT, "experiments", "fig4.sh"), *args],
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def _stand_in_train(body: str) -> None:
    """./train.py: parses the run directory and seed as fig4.sh passes them, then runs body."""
    os.makedirs(os.path.join("runs", "demos"))
    open(os.path.join("runs", "demos", "chain2_200.npz"), "w").close()  # no demonstrations made
    with open("train.py", "w") as f:
        f.write(f"""import json, os, shutil, sys, tarfile
args = sys.argv[1:]
run = args[args.index("--resume" if "--resume" in args else "--out") + 1]
seed = int(args[args.index("--seed") + 1]) if "--seed" in args else None
def leave_run_files():
    shutil.copy({os.path.join(SHIPPED, "metrics.csv.gz")!r}, run)
    config = {{**json.load(open({os.path.join(SHIPPED, "config.json")!r})), "seed": seed}}
    json.dump(config, open(os.path.join(run, "config.json"), "w"))
""" + body)


def test_fig4_script_skips_the_runs_of_an_earlier_bundle_and_packs_them_with_its_own(tmp_path, monkeypatch):
    """MERGE=BUNDLE carries a sweep over sessions: runs the bundle holds are not trained again
    (no demonstrations made either), a finished run directory is not retrained, and the new
    bundle holds both."""
    monkeypatch.chdir(tmp_path)
    for seed in (0, 1):
        os.makedirs(RUN.format(seed))
        shutil.copy(os.path.join(SHIPPED, "metrics.csv.gz"), RUN.format(seed))
        with open(os.path.join(SHIPPED, "config.json")) as f:
            config = {**json.load(f), "seed": seed, "actor_network": "mlp", "critic_network": "mlp"}
        with open(os.path.join(RUN.format(seed), "config.json"), "w") as f:
            json.dump(config, f)
    analysis.pack_runs([RUN.format(0)], "earlier.runs.json.gz", note="call 1")
    shutil.rmtree(RUN.format(0))  # a new session: only the bundle is left
    with open(os.path.join(RUN.format(1), "train.log"), "w") as f:
        f.write(f'done: {RUN.format(1)} (env steps 600320) {{"reward/mean": 9.0}}\nwall_s 7\n')
    # a run copied back from the GPU machine (TAR=): its policy in export/, no checkpoints/
    shutil.copytree(POLICY, os.path.join(RUN.format(1), "export"))
    os.makedirs(os.path.join(RUN.format(1), "tensorboard"))
    open(os.path.join(RUN.format(1), "tensorboard", "events"), "w").close()
    out = _fig4({"MERGE": "earlier.runs.json.gz", "EVAL_EPISODES": "1", "TAR": "runs.tgz"}, "skill2", "0 1", "1", "mlp")
    assert f"skip {RUN.format(0)} (in earlier.runs.json.gz)" in out
    assert f"skip {RUN.format(1)} (finished)" in out and "0 to train" in out
    # the finished run lacks its evaluation: made from its export/ (the bundled one is not asked)
    assert os.path.isfile(os.path.join(RUN.format(1), "skill_eval.json")), out
    assert "skill2_mlp_seed0:" not in out
    assert not os.path.exists(os.path.join("runs", "demos"))
    bundle = os.path.join("out", "fig4_skill2.runs.json.gz")
    assert analysis.bundle_run_paths(bundle) == [RUN.format(s) for s in (0, 1)]
    packed = {r["path"]: r for r in analysis.read_bundle(bundle)[1]}
    assert packed[RUN.format(1)]["end_eval"]["episodes"] == 1
    described = analysis.describe_groups(analysis.group_runs(analysis.load_runs([bundle])))
    assert described.endswith(": 2 run(s), seed(s) 0, 1: skill2_mlp_seed{0,1}"), described  # named once
    assert packed[RUN.format(1)]["log_tail"] == [f"done: {RUN.format(1)} (env steps 600320)", "wall_s 7"]  # metrics: columns
    with tarfile.open("runs.tgz") as tar:
        names = tar.getnames()
    assert f"{RUN.format(1)}/export/policy.msgpack" in names and f"{RUN.format(1)}/config.json" in names
    assert not any("tensorboard" in n for n in names)  # checkpoints/ likewise (a trained run: too slow here)


def test_fig4_script_tars_each_run_as_it_finishes(tmp_path, monkeypatch):
    """TAR=FILE is rewritten after each run, so a call killed at the device's time limit still
    returns the runs finished before it. The stand-in leaves a GPU run's files (export/,
    metrics, config) and lists the tar as it stands when its run starts."""
    monkeypatch.chdir(tmp_path)
    _stand_in_train(f"""if os.path.exists("runs.tgz"):
    print("tar before this run:", " ".join(tarfile.open("runs.tgz").getnames()))
shutil.copytree({POLICY!r}, os.path.join(run, "export"))
leave_run_files()
print(f"done: {{run}} (env steps 600320)")
""")
    _fig4({"JOBS": "1", "TAR": "runs.tgz"}, "skill2", "0 1", "1", "mlp")
    with open(os.path.join(RUN.format(1), "train.log")) as f:
        before_second = f.read()
    assert f"{RUN.format(0)}/export/policy.msgpack" in before_second, before_second
    assert "skill2_mlp_seed1" not in before_second.split("tar before this run:")[1].split("\n")[0]
    with tarfile.open("runs.tgz") as tar:
        names = tar.getnames()
    assert all(f"{RUN.format(s)}/export/policy.msgpack" in names for s in (0, 1))
    assert not [n for n in os.listdir(".") if n.endswith(".part")]


def test_fig4_script_resumes_a_run_stopped_short_and_keeps_it_out_until_finished(tmp_path, monkeypatch):
    """A run stopped short of ENV_STEPS (max_minutes, from MINUTES or DEADLINE) prints "done:"
    too: it is not skipped, tarred or packed, and the next call resumes it from checkpoints/.
    DEADLINE starts no run under four minutes before it, else caps its max_minutes. The
    stand-in stops every run at half the steps until ./finish exists."""
    monkeypatch.chdir(tmp_path)
    _stand_in_train(f"""print("args:", " ".join(args))
if os.path.exists("finish"):
    shutil.copytree({POLICY!r}, os.path.join(run, "export"))
    print(f"done: {{run}} (env steps 600320)")
else:
    os.makedirs(os.path.join(run, "checkpoints", "234"), exist_ok=True)  # orbax's step folder
    leave_run_files()
    print(f"done: {{run}} (env steps 300160)")
""")
    run, args, bundle = RUN.format(0), ("skill2", "0", "9", "mlp"), os.path.join("out", "fig4_skill2.runs.json.gz")
    log = os.path.join(run, "train.log")
    assert "not started" in _fig4({"DEADLINE": "100"}, *args) and not os.path.exists(run)
    assert f"{run}: stopped short" in _fig4({"DEADLINE": "300", "TAR": "runs.tgz"}, *args)
    assert not os.path.exists("runs.tgz") and analysis.bundle_run_paths(bundle) == []
    assert 4.4 < float(open(log).readline().split("max_minutes=")[-1]) <= 4.5  # (300 - 30) / 60, less the start
    open(log, "a").write("wall_s 100\n")  # as if that call took 100 s
    assert f"{run}: stopped short" in _fig4({}, *args)
    assert f"args: --resume {run} --no-progress --set max_minutes=9" in open(log).read().splitlines()
    os.rename(log, run + ".log")  # as a killed resume leaves it
    open("finish", "w").close()
    assert "1 to train" in _fig4({"TAR": "runs.tgz"}, *args)
    walls = [int(line.split()[1]) for line in open(log) if line.startswith("wall_s")]
    assert walls[1] == 100 and walls[3] >= walls[2] >= 100 and open(log).read().count("resumed:") == 2, walls
    assert f"{run}/export/policy.msgpack" in tarfile.open("runs.tgz").getnames()
    assert analysis.bundle_run_paths(bundle) == [run] and f"skip {run} (finished)" in _fig4({}, *args)
    # a run killed before its first checkpoint (orbax made checkpoints/ empty) is trained afresh
    os.makedirs(os.path.join(RUN.format(1), "checkpoints"))
    open(RUN.format(1) + ".log", "w").write("killed\n")
    _fig4({}, "skill2", "1", "9", "mlp")
    assert "args: --config skill2_mlp --seed 1" in open(os.path.join(RUN.format(1), "train.log")).read()
    assert "killed" not in open(os.path.join(RUN.format(1), "train.log")).read()


def test_fig4_script_trains_a_variants_fresh_seeds_in_one_program(tmp_path, monkeypatch):
    """TOGETHER=1: the fresh seeds go to one `train.py --seeds`, the runs stopped short to one
    `train.py --resume RUNS` (each run's train.log with its own done line, walls summed); all
    are tarred and packed."""
    monkeypatch.chdir(tmp_path)
    _stand_in_train(f"""print("args:", " ".join(args))
if "--resume" in args:
    runs = args[args.index("--resume") + 1:args.index("--no-progress")]
else:
    runs = [run.replace("{{seed}}", s) for s in args[args.index("--seeds") + 1:args.index("--out")]]
for run in runs:
    seed = int(run.rsplit("_seed", 1)[1])
    if "--resume" in args:
        shutil.copytree({POLICY!r}, os.path.join(run, "export"))
    else:  # exported by fig4.sh (the slow stand-in below), one run after the other
        os.makedirs(os.path.join(run, "checkpoints", "157"))
    leave_run_files()
    print(f"done: {{run}} (env steps 600320)")
""")
    for seed in (2, 3):
        os.makedirs(os.path.join(RUN.format(seed), "checkpoints", "234"))
        open(os.path.join(RUN.format(seed), "train.log"), "w").write(f"done: {RUN.format(seed)} (env steps 300160)\nwall_s 50\n")
    os.makedirs("bin")  # python3: `-m hiker_jax.policy_io` takes 1.5 s (an export), else the real one
    with open(os.path.join("bin", "python3"), "w") as f:
        f.write(f'#!/bin/sh\n[ "$2" = hiker_jax.policy_io ] && sleep 1.5 && cp -r {POLICY} "$6" && exit 0\n'
                f'exec {sys.executable} "$@"\n')
    os.chmod(os.path.join("bin", "python3"), 0o755)
    out = _fig4({"TOGETHER": "1", "TAR": "runs.tgz"}, "skill2", "0 1 2 3", "9", "mlp", path_first=[os.path.abspath("bin")])
    assert out.count("s (seeds 0 1 together)") == 2 and out.count("s (seeds 2 3 together)") == 2, out
    assert "stopped short" not in out and "0 to train" not in out
    for seed in (0, 1, 2, 3):
        log = open(os.path.join(RUN.format(seed), "train.log")).read()
        args = ("--config skill2_mlp --seeds 0 1 --out runs/fig4/skill2_mlp_seed{seed} --no-progress" if seed < 2 else
                f"--resume {RUN.format(2)} {RUN.format(3)} --no-progress --set max_minutes=9")
        assert f"args: {args}" in log and log.splitlines()[-2] == f"seeds {' '.join(map(str, (0, 1) if seed < 2 else (2, 3)))} in one program"
        assert [line for line in log.splitlines() if line.startswith("done:")][-1] == f"done: {RUN.format(seed)} (env steps 600320)"
        assert log.count("done:") == (1 if seed < 2 else 2) and int(log.splitlines()[-1].split()[1]) >= (50 if seed > 1 else 0)
    walls = [int(open(os.path.join(RUN.format(s), "train.log")).read().split()[-1]) for s in range(4)]
    assert walls[0] == walls[1] and walls[2] == walls[3], walls  # the group's wall, not its exports'
    names = tarfile.open("runs.tgz").getnames()
    assert all(f"{RUN.format(s)}/export/policy.msgpack" in names for s in (0, 1, 2, 3))
    assert analysis.bundle_run_paths(os.path.join("out", "fig4_skill2.runs.json.gz")) == [RUN.format(s) for s in range(4)]
