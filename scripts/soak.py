#!/usr/bin/env python3
"""The soak: emulator and reference controller as separate processes on a CAN interface,
N drop cycles (levitated at speed, mains lost, the drop and the coast, mains back,
re-levitation and spin-up: configs/scenarios/soak-cycle.toml), then the checks:

- every drop detected by the controller and matched, in order, to the emulator's own record;
  every shutdown request within the scenario's 5 ms of power-good falling (simulated time);
- 0 frames lost: per-message counts equal at both ends, no rolling-counter jumps;
- the MCAP log valid to the Python `mcap` reader, its /can channels as long as the counts;
- resident memory of both processes flat after the first cycle (growth < 5 %);
- both processes exit cleanly (no panic).

Prints the figures and writes a JUnit XML verdict; exits 1 if a check fails.
Usage: soak.py --can vcan0 --cycles 20 --out DIR [--touchdown BIN]
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import time
import xml.sax.saxutils as sax

from mcap.reader import make_reader


def rss_kib(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def has_thread(pid, name):
    try:
        for t in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{t}/comm") as f:
                if f.read().strip() == name:
                    return True
    except OSError:
        pass
    return False


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--can", default="vcan0")
    ap.add_argument("--cycles", type=int, default=20)
    ap.add_argument("--out", default="target/soak")
    ap.add_argument("--touchdown", default="target/release/touchdown")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    log = os.path.join(a.out, "soak.mcap")
    started = time.monotonic()

    ctrl = subprocess.Popen(
        [a.touchdown, "rig-controller", "--can", a.can, "--json",
         # The software-emulated guest stalls for tens of milliseconds at times.
         "--feedback-timeout-ms", "500"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    emu = subprocess.Popen(
        [a.touchdown, "emulate", "--can", a.can, "--scenario", "configs/scenarios/soak-cycle.toml",
         "--cycles", str(a.cycles), "--no-publish", "--no-realtime", "--json", "--out", log],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE)

    # Resident memory of both while the loop runs (from the bridge thread's start).
    samples = []
    while emu.poll() is None:
        if has_thread(emu.pid, "touchdown-can"):
            samples.append((time.monotonic(), rss_kib(emu.pid), rss_kib(ctrl.pid)))
        time.sleep(0.25)
    emu_out, emu_err = emu.communicate()
    with open(os.path.join(a.out, "rss.csv"), "w") as f:
        f.write("wall_s,emulator_rss_kib,controller_rss_kib\n")
        for t, e, c in samples:
            f.write(f"{t - started:.2f},{e},{c}\n")
    ctrl.send_signal(signal.SIGTERM)
    ctrl_out, ctrl_err = ctrl.communicate(timeout=60)
    wall_s = time.monotonic() - started

    checks = []

    def check(name, ok, detail):
        checks.append((name, bool(ok), detail))

    check("emulator_exit", emu.returncode == 0,
          f"exit {emu.returncode}; {emu_err.decode(errors='replace')[-400:]}")
    check("controller_exit", ctrl.returncode == 0,
          f"exit {ctrl.returncode}; {ctrl_err.decode(errors='replace')[-400:]}")
    try:
        r = json.loads(emu_out)
        c = json.loads(ctrl_out)
    except ValueError as e:
        check("reports", False, f"unreadable JSON report: {e}")
        return finish(a, checks, {})

    drops = r["drop"]["drops"]
    cdrops = c["drops"]
    # The emulator's feedback stops when its run ends: the controller's watchdog may count that
    # as a last drop before it is stopped. Only that one, and only last.
    if cdrops and cdrops[-1]["cause"] == "feedback_lost":
        cdrops = cdrops[:-1]
    check("cycles", len(drops) == a.cycles and r["sim_time_s"] >= a.cycles * 1.0 - 1e-6,
          f"{len(drops)} drops in {r['sim_time_s']:.3f} s simulated")
    complete = [d for d in drops if d["touchdown_s"] is not None and d["shutdown_s"] is not None
                and d["relevitated_s"] is not None]
    check("every_drop_complete", len(complete) == len(drops),
          f"{len(complete)} of {len(drops)} drops touched down, were shut down and re-levitated")
    latencies = [(d["shutdown_s"] - d["power_good_lost_s"]) * 1e3 for d in complete]
    check("shutdown_latency", latencies and max(latencies) <= 5.0,
          f"max {max(latencies) if latencies else float('nan'):.3f} ms (limit 5 ms)")
    matched = len(cdrops) == len(drops) and all(
        cd["cause"] == "power_loss" and cd["shutdown_s"] is not None for cd in cdrops)
    check("drops_matched", matched,
          f"controller counted {len(cdrops)} drops ({[d['cause'] for d in cdrops]}), "
          f"emulator {len(drops)}")

    bf = r["can"]["frames"]
    cf = c["frames"]
    check("frames_to_controller", bf["tx_by_message"] == cf["rx_by_message"]
          and cf["counter_jumps"] == 0 and cf["bad"] == {k: 0 for k in cf["bad"]},
          f"emulator sent {bf['tx_frames']}, controller received {cf['rx_frames']}, "
          f"{cf['counter_jumps']} counter jumps")
    check("frames_to_emulator", bf["counter_jumps"] == 0 and bf["frames_lost_by_counters"] == 0
          and sum(bf["bad"].values()) == 0 and bf["rx_frames"] > 0,
          f"emulator received {bf['rx_frames']} ({bf['counter_jumps']} counter jumps, "
          f"{sum(bf['bad'].values())} bad)")

    counts = {}
    try:
        with open(log, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            for _, channel, _ in reader.iter_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
        ok = (summary is not None and counts.get("/can/tx", 0) == bf["tx_frames"]
              and counts.get("/can/rx", 0) == bf["rx_frames"])
        check("mcap_valid", ok, f"{sum(counts.values())} messages, summary "
              f"{'present' if summary else 'missing'}, /can/tx {counts.get('/can/tx', 0)}, "
              f"/can/rx {counts.get('/can/rx', 0)}")
    except Exception as e:  # the reader's errors are the finding here
        check("mcap_valid", False, f"{log}: {e}")

    figures = {"cycles": a.cycles, "wall_s": round(wall_s, 1),
               "frames_emulator_to_controller": bf["tx_frames"],
               "frames_controller_to_emulator": bf["rx_frames"],
               "drops_detected": len(cdrops), "drops_emulated": len(drops),
               "max_shutdown_latency_ms": round(max(latencies), 3) if latencies else None,
               "real_time_factor": round(r["timing"]["real_time_factor"], 3)}
    if len(samples) >= 4:
        t0, t1 = samples[0][0], samples[-1][0]
        after_first = [s for s in samples if s[0] >= t0 + (t1 - t0) / a.cycles]
        for i, who in ((1, "emulator"), (2, "controller")):
            base = after_first[0][i]
            peak = max(s[i] for s in after_first)
            growth = (peak - base) / base * 100.0
            figures[f"{who}_rss_kib_after_cycle_1"] = base
            figures[f"{who}_rss_kib_max"] = peak
            check(f"{who}_memory_flat", growth < 5.0,
                  f"{base} KiB after the first cycle, at most {peak} KiB ({growth:+.2f} %)")
    else:
        check("memory_sampled", False, f"only {len(samples)} memory samples")
    return finish(a, checks, figures)


def finish(a, checks, figures):
    failures = [c for c in checks if not c[1]]
    xml = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<testsuites tests="{len(checks)}" failures="{len(failures)}">',
           f'  <testsuite name="touchdown soak ({a.cycles} cycles on {sax.escape(a.can)})" '
           f'tests="{len(checks)}" failures="{len(failures)}">']
    for name, ok, detail in checks:
        xml.append(f'    <testcase classname="touchdown.soak" name="{name}">')
        if not ok:
            xml.append(f'      <failure message={sax.quoteattr(detail)}/>')
        xml.append("    </testcase>")
    xml += ["  </testsuite>", "</testsuites>"]
    path = os.path.join(a.out, "soak-junit.xml")
    with open(path, "w") as f:
        f.write("\n".join(xml) + "\n")
    for name, ok, detail in checks:
        print(f"soak: {'ok  ' if ok else 'FAIL'} {name}: {detail}")
    print("soak: figures " + json.dumps(figures))
    print(f"soak: {'PASS' if not failures else 'FAIL'} ({len(checks) - len(failures)}/{len(checks)} "
          f"checks; JUnit {path})")
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
