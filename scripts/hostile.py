#!/usr/bin/env python3
"""Hostile traffic against a running emulator: the emulator and the reference controller as
separate processes on a CAN interface, once clean and once with a third process
(`touchdown can-traffic`) sending FRAMES malformed frames in bursts while the drop runs: every
protocol id with wrong lengths and garbage, remote frames, CAN FD frames of every length,
unknown and extended ids, enum values past their tables (valid frames with spoofed contents
would be obeyed, by the controller as by any receiver: they are not sent). The checks:

- both runs end cleanly (no crash), their logs valid to the Python `mcap` reader;
- every hostile frame is counted, by kind, at both the emulator and the controller, and the
  clean run counts none;
- the verdict's judged checks (those not untrusted for lost real time) are the clean run's, and
  so are the drop's count and the controller's drops.

Prints the figures; exits 1 if a check fails.
Usage: hostile.py --can vcan0 --frames 1000000 --seed 1 --duration-s 10 --out DIR [--touchdown BIN]
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader

from soak import has_thread


def run(a, name, frames, duration_s):
    """One run of `duration_s` simulated: controller, emulator, and (frames > 0) the traffic;
    the three reports."""
    log = os.path.join(a.out, f"{name}.mcap")
    ctrl = subprocess.Popen([a.touchdown, "rig-controller", "--can", a.can, "--json",
                             "--feedback-timeout-ms", "500"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    emu = subprocess.Popen([a.touchdown, "emulate", "--can", a.can, "--no-publish",
                            "--no-realtime", "--json", "--duration-s", str(duration_s),
                            "--out", log], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    launched = time.monotonic()
    while not has_thread(emu.pid, "touchdown-can"):
        if emu.poll() is not None:
            break
        time.sleep(0.1)
    time.sleep(0.5)
    sent, traffic_s = None, 0.0
    if frames:
        started = time.monotonic()
        t = subprocess.run([a.touchdown, "can-traffic", "--can", a.can, "--frames", str(frames),
                            "--seed", str(a.seed), "--burst", str(a.burst), "--json"],
                           capture_output=True)
        traffic_s = time.monotonic() - started
        sent = json.loads(t.stdout) if t.returncode == 0 else {"error": t.stderr.decode()[-400:]}
        sent["still_running"] = emu.poll() is None
    emu_out, emu_err = emu.communicate()
    wall_s = time.monotonic() - launched
    ctrl.send_signal(signal.SIGTERM)
    ctrl_out, ctrl_err = ctrl.communicate(timeout=60)
    return {
        "emulator_exit": emu.returncode, "controller_exit": ctrl.returncode,
        "emulator": json.loads(emu_out) if emu_out.strip() else None,
        "controller": json.loads(ctrl_out) if ctrl_out.strip() else None,
        "stderr": (emu_err + ctrl_err).decode(errors="replace")[-600:],
        "sent": sent, "traffic_s": traffic_s, "log": log, "wall_s": wall_s,
    }


def judged(report):
    """The verdict's checks that are not untrusted, by name: passed or not."""
    v = (report or {}).get("verdict") or {}
    return {c["name"]: c["pass"] for c in v.get("checks", []) if not c.get("untrusted")}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--can", default="vcan0")
    ap.add_argument("--frames", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--burst", type=int, default=32)
    ap.add_argument("--duration-s", type=float, default=10.0,
                    help="the clean run's simulated time; the noisy run's is sized to outlast "
                         "the traffic")
    ap.add_argument("--slowest-frames-per-s", type=float, default=2500.0,
                    help="the lowest sending rate to size the noisy run for (the software guest "
                         "sends about 5,500 a second)")
    ap.add_argument("--out", default="target/hostile")
    ap.add_argument("--touchdown", default="target/release/touchdown")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    clean = run(a, "clean", 0, a.duration_s)
    # The emulator runs in virtual time as fast as it can (about 0.2x real time in the software
    # guest): the noisy run simulates long enough, at the clean run's pace, to still be running
    # when the last frame is sent at the slowest rate expected.
    pace = (clean["emulator"] or {}).get("sim_time_s", a.duration_s) / max(clean["wall_s"], 1e-3)
    noisy_s = max(a.duration_s, round(pace * a.frames / a.slowest_frames_per_s + 2.0, 1))
    noisy = run(a, "noisy", a.frames, noisy_s)
    checks = []

    def check(name, ok, detail):
        checks.append((name, bool(ok), detail))

    for label, r in (("clean", clean), ("noisy", noisy)):
        # 0 pass, 1 a failed check, 3 INCONCLUSIVE: a verdict, not a crash.
        check(f"{label}_exits", r["emulator_exit"] in (0, 1, 3) and r["controller_exit"] == 0
              and r["emulator"] is not None and r["controller"] is not None,
              f"emulator exit {r['emulator_exit']}, controller exit {r['controller_exit']}; "
              f"{r['stderr'][-300:]}")
        try:
            with open(r["log"], "rb") as f:
                n = sum(1 for _ in make_reader(f).iter_messages())
            check(f"{label}_log_valid", n > 0, f"{n} messages")
        except Exception as e:  # the reader's errors are the finding here
            check(f"{label}_log_valid", False, str(e))
    if any(not ok for _, ok, _ in checks):
        return finish(checks, {})
    sent = noisy["sent"]
    check("traffic_sent", "error" not in sent and sent["send_errors"] == 0
          and sent["still_running"], f"{sent}")
    expected = {
        "unknown_id": sent["unknown_standard_id"] + sent["extended_id"],
        "wrong_length": sent["wrong_length"], "remote": sent["remote"],
        "out_of_range": sent["out_of_range"], "fd": sent["fd"],
    }
    for who, frames in (("emulator", noisy["emulator"]["can"]["frames"]),
                        ("controller", noisy["controller"]["frames"])):
        bad = frames["bad"]
        got = {k: bad[k] for k in expected}
        check(f"{who}_counted_every_frame", got == expected,
              f"counted {got}, sent {expected}")
    for who, frames in (("emulator", clean["emulator"]["can"]["frames"]),
                        ("controller", clean["controller"]["frames"])):
        check(f"clean_{who}_counted_nothing_bad", sum(frames["bad"].values()) == 0,
              f"{frames['bad']}")
    jc, jn = judged(clean["emulator"]), judged(noisy["emulator"])
    check("verdict_unchanged", jc == jn, f"clean {jc}, with the traffic {jn}")
    dc, dn = len(clean["emulator"]["drop"]["drops"]), len(noisy["emulator"]["drop"]["drops"])
    cc = [d["cause"] for d in clean["controller"]["drops"]]
    cn = [d["cause"] for d in noisy["controller"]["drops"]]
    check("drops_unchanged", dc == dn and cc == cn,
          f"emulator drops {dc} and {dn}, controller's {cc} and {cn}")
    figures = {"frames": a.frames, "seed": a.seed, "noisy_sim_s": noisy_s,
               "traffic_s": round(noisy["traffic_s"], 1),
               "frames_per_s": round(a.frames / noisy["traffic_s"]) if noisy["traffic_s"] else None,
               "sent_by_kind": {k: v for k, v in sent.items() if k != "still_running"},
               "emulator_rx_frames": noisy["emulator"]["can"]["frames"]["rx_frames"],
               "controller_rx_frames": noisy["controller"]["frames"]["rx_frames"],
               "verdict_clean": clean["emulator"]["verdict"]["status"],
               "verdict_noisy": noisy["emulator"]["verdict"]["status"]}
    return finish(checks, figures)


def finish(checks, figures):
    for name, ok, detail in checks:
        print(f"hostile: {'ok  ' if ok else 'FAIL'} {name}: {detail}")
    print("hostile: figures " + json.dumps(figures))
    failures = [c for c in checks if not c[1]]
    print(f"hostile: {'PASS' if not failures else 'FAIL'} ({len(checks) - len(failures)}/"
          f"{len(checks)} checks)")
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
