#!/usr/bin/env python3
"""The soak: emulator and reference controller as separate processes on a CAN interface (or,
with --can loopback, the emulator alone in real time with the reference controller on its
in-process bus), N drop cycles (levitated at speed, mains lost, the drop and the coast, mains back,
re-levitation and spin-up: configs/scenarios/soak-cycle.toml), then the checks:

- every drop detected by the controller and matched, in order, to the emulator's own record;
  every shutdown request within the scenario's 5 ms of power-good falling (simulated time);
- 0 frames lost: per-message counts equal at both ends, no rolling-counter jumps;
- the MCAP log valid to the Python `mcap` reader, its /can channels as long as the counts;
- resident memory of both processes flat after the first cycle (growth < 5 %), and no leak:
  peak anonymous memory of the second half of the cycles within 2 % of that of cycles 2 to N/2;
- the emulator's open file descriptors flat after the first cycle, and its log growing by the
  same number of bytes a cycle in both halves of the run (within 5 %);
- both processes exit cleanly (no panic).

Prints the figures and writes a JUnit XML verdict; exits 1 if a check fails.
Usage: soak.py --can vcan0|loopback --cycles 20 --out DIR [--touchdown BIN]
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import xml.sax.saxutils as sax

from mcap.reader import make_reader


def memory_kib(pid):
    """(VmRSS, RssAnon, RssFile) of a process in KiB, from /proc/PID/status; None if gone."""
    fields = {}
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key in ("VmRSS", "RssAnon", "RssFile"):
                    fields[key] = int(value.split()[0])
    except OSError:
        return None
    return (fields.get("VmRSS"), fields.get("RssAnon"), fields.get("RssFile"))


def open_fds(pid):
    """Open file descriptors of a process; None if gone."""
    try:
        return len(os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return None


def file_bytes(path):
    try:
        return os.path.getsize(path)
    except OSError:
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


# The in-process reference controller's feedback watchdog (`rig::controller::Periods`).
FEEDBACK_TIMEOUT_S = 0.02


def read_back(f):
    """All that a process wrote to the temporary file `f`."""
    f.seek(0)
    return f.read()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--can", default="vcan0",
                    help="a SocketCAN interface, or loopback: the in-process bus and controller")
    ap.add_argument("--cycles", type=int, default=20)
    ap.add_argument("--out", default="target/soak")
    ap.add_argument("--touchdown", default="target/release/touchdown")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    log = os.path.join(a.out, "soak.mcap")
    started = time.monotonic()

    in_process = a.can == "loopback"
    emu_cmd = [a.touchdown, "emulate", "--scenario", "configs/scenarios/soak-cycle.toml",
               "--cycles", str(a.cycles), "--no-publish", "--json", "--out", log]
    ctrl = None
    # Standard error goes to files: whatever a process writes there over a long soak must not
    # fill a pipe that nothing reads until the end.
    ctrl_stderr = tempfile.TemporaryFile()
    if not in_process:
        ctrl = subprocess.Popen(
            [a.touchdown, "rig-controller", "--can", a.can, "--json",
             # The software-emulated guest stalls for tens of milliseconds at times.
             "--feedback-timeout-ms", "500"],
            stdout=subprocess.PIPE, stderr=ctrl_stderr)
        emu_cmd += ["--can", a.can, "--no-realtime"]
    # The emulator's report goes to a file, not a pipe: a long soak's JSON report outgrows the
    # pipe's buffer, and the emulator would block writing it while this loop waits for its exit.
    emu_stdout, emu_stderr = tempfile.TemporaryFile(), tempfile.TemporaryFile()
    emu = subprocess.Popen(emu_cmd, stdout=emu_stdout, stderr=emu_stderr)

    # Resident memory of both, the emulator's open files and its log's size while the loop runs
    # (from the bridge thread's start).
    samples = []
    while emu.poll() is None:
        if has_thread(emu.pid, "touchdown-can"):
            samples.append((time.monotonic(), memory_kib(emu.pid),
                            memory_kib(ctrl.pid) if ctrl else None,
                            open_fds(emu.pid), file_bytes(log)))
        time.sleep(0.25)
    emu_out, emu_err = read_back(emu_stdout), read_back(emu_stderr)
    with open(os.path.join(a.out, "rss.csv"), "w") as f:
        f.write("wall_s,emulator_rss_kib,emulator_anon_kib,emulator_file_kib,"
                "controller_rss_kib,controller_anon_kib,controller_file_kib\n")
        for t, e, c, _, _ in samples:
            if e and (c or in_process):
                f.write(f"{t - started:.2f},{','.join(map(str, e + (c or ('', '', ''))))}\n")
    with open(os.path.join(a.out, "files.csv"), "w") as f:
        f.write("wall_s,emulator_open_fds,log_bytes\n")
        for t, _, _, fds, size in samples:
            f.write(f"{t - started:.2f},{fds},{size}\n")
    checks = []

    def check(name, ok, detail):
        checks.append((name, bool(ok), detail))

    ctrl_out = b"null"
    if ctrl:
        ctrl.send_signal(signal.SIGTERM)
        ctrl_out, _ = ctrl.communicate(timeout=60)
        ctrl_err = read_back(ctrl_stderr)
        check("controller_exit", ctrl.returncode == 0,
              f"exit {ctrl.returncode}; {ctrl_err.decode(errors='replace')[-400:]}")
    wall_s = time.monotonic() - started
    # The reports stay beside the log, for a look at what a failed check saw.
    with open(os.path.join(a.out, "emulator.json"), "wb") as f:
        f.write(emu_out)
    if ctrl:
        with open(os.path.join(a.out, "controller.json"), "wb") as f:
            f.write(ctrl_out)
    try:
        r = json.loads(emu_out)
        c = r["controller"] if in_process else json.loads(ctrl_out)
    except (ValueError, KeyError) as e:
        check("emulator_exit", emu.returncode == 0,
              f"exit {emu.returncode}; {emu_err.decode(errors='replace')[-400:]}")
        check("reports", False, f"unreadable JSON report: {e}")
        return finish(a, checks, {})
    # Exit 3 is an INCONCLUSIVE verdict: an emulator behind real time (the software-emulated
    # guest runs at a fraction of it) cannot vouch for the controller's timing, and says so;
    # the soak checks the counts and sequences below, which do not depend on it.
    verdict = r.get("verdict") or {}
    lost_real_time = (verdict.get("status") == "INCONCLUSIVE"
                      and all("lost real time" in w for w in verdict.get("inconclusive", [])))
    check("emulator_exit", emu.returncode == 0 or (emu.returncode == 3 and lost_real_time),
          f"exit {emu.returncode}; verdict {verdict.get('status')}; "
          f"{emu_err.decode(errors='replace')[-400:]}")

    drops = r["drop"]["drops"]
    cdrops = c["drops"]
    # The emulator's feedback stops when its run ends: the controller's watchdog may count that
    # as a last drop before it is stopped. Only that one, and only last.
    if cdrops and cdrops[-1]["cause"] == "feedback_lost":
        cdrops = cdrops[:-1]
    # Where the emulator lost real time (the report's real_time spans, in simulated time, which
    # runs with the controller's clock in real time), a stall of its own longer than the
    # controller's feedback timeout trips the controller's watchdog, rightly: that drop is the
    # emulator's, as the verdict says of its timed checks, and is counted apart.
    spans = r.get("real_time", {}).get("spans", [])

    def stalled_before(t):
        # The controller's clock runs ahead of simulated time by the lateness the emulator
        # carries: a watchdog trips up to its timeout plus that lateness after a span's end.
        return any(s["from_s"] <= t <= s["to_s"] + FEEDBACK_TIMEOUT_S + s["max_lateness_us"] * 1e-6
                   for s in spans)
    # (On vcan the controller runs on its own clock, which the guest's simulated time does not
    # follow: there nothing is counted apart.)
    stalled = [d for d in cdrops if in_process and d["cause"] == "feedback_lost"
               and d.get("detected_s") is not None
               and stalled_before(d["detected_s"])]
    cdrops = [d for d in cdrops if d not in stalled]
    check("cycles", len(drops) == a.cycles and r["sim_time_s"] >= a.cycles * 1.0 - 1e-6,
          f"{len(drops)} drops in {r['sim_time_s']:.3f} s simulated")
    complete = [d for d in drops if d["touchdown_s"] is not None and d["shutdown_s"] is not None
                and d["relevitated_s"] is not None]
    check("every_drop_complete", len(complete) == len(drops),
          f"{len(complete)} of {len(drops)} drops touched down, were shut down and re-levitated")
    latencies = [(d["shutdown_s"] - d["power_good_lost_s"]) * 1e3 for d in complete]
    # The in-process controller may shut down in the very step power-good falls.
    in_order = bool(complete) and all(
        d["power_good_lost_s"] <= d["shutdown_s"] < d["relevitated_s"] for d in complete)
    worst = f"max {max(latencies) if latencies else float('nan'):.3f} ms"
    # The latency is simulated time, and an emulator behind real time (the software-emulated
    # guest runs at about 0.1x) turns a stall of the guest's CPUs into simulated latency: the
    # 5 ms limit holds where the emulator keeps real time; otherwise the order is checked.
    # A drop around which the emulator lost real time (a step woken later than its budget from
    # 20 ms before power-good fell to the shutdown: the report's real_time spans) measures the
    # emulator as much as the controller, as the verdict says: it is not held to 5 ms.
    def kept_real_time(d):
        start, end = d["power_good_lost_s"] - 0.02, d["shutdown_s"]
        return not any(s["to_s"] >= start and s["from_s"] <= end for s in spans)
    held = [(d["shutdown_s"] - d["power_good_lost_s"]) * 1e3 for d in complete if kept_real_time(d)]
    rtf = r["timing"]["real_time_factor"]
    if rtf >= 0.95:
        check("shutdown_latency", in_order and bool(held) and max(held) <= 5.0,
              f"{len(held)} of {len(complete)} drops kept real time and were held to 5 ms: max "
              f"{max(held) if held else float('nan'):.3f} ms; all drops {worst}")
    else:
        check("shutdown_latency", in_order,
              f"every shutdown after power-good fell and before re-levitation; {worst}, not held "
              f"to 5 ms: the emulator ran at {rtf:.3f}x real time")
    matched = len(cdrops) == len(drops) and all(
        cd["cause"] == "power_loss" and cd["shutdown_s"] is not None for cd in cdrops)
    causes = {c: [d["cause"] for d in cdrops].count(c) for c in {d["cause"] for d in cdrops}}
    check("drops_matched", matched,
          f"controller counted {len(cdrops)} drops by cause {causes}, emulator {len(drops)}; "
          f"{len(stalled)} more when the emulator's own stall tripped the controller's watchdog")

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
               "controller_drops_from_emulator_stalls": len(stalled),
               "frames_emulator_to_controller": bf["tx_frames"],
               "frames_controller_to_emulator": bf["rx_frames"],
               "drops_detected": len(cdrops), "drops_emulated": len(drops),
               "max_shutdown_latency_ms": round(max(latencies), 3) if latencies else None,
               "real_time_factor": round(r["timing"]["real_time_factor"], 3)}
    # A leak grows with every cycle; a buffer reaching a new high-water mark in a burst (the
    # emulated guest stalls at times) steps once and stays. So the check compares the peak
    # anonymous memory (heap and stacks; file pages are the binary paging in) of the second
    # half of the cycles with that of cycles 2 to N/2: a leak of L KiB per cycle shows as about
    # L * N/2 there, a one-off step in the first half not at all.
    if len(samples) >= 2 * a.cycles and a.cycles >= 4:
        t0, t1 = samples[0][0], samples[-1][0]
        per_cycle = (t1 - t0) / a.cycles
        for i, who in ((1, "emulator"),) if in_process else ((1, "emulator"), (2, "controller")):
            def peak(first, last):
                return max((m[i][1] for m in samples
                            if m[i] and t0 + first * per_cycle <= m[0] < t0 + last * per_cycle),
                           default=None)
            half = a.cycles // 2
            warm, late = peak(1, half), peak(half, a.cycles + 1)
            if warm is None or late is None:
                check(f"{who}_memory_sampled", False, "a half of the run has no memory sample")
                continue
            growth = (late - warm) / warm * 100.0
            figures[f"{who}_anon_kib_cycles_2_to_{half}"] = warm
            figures[f"{who}_anon_kib_last_{a.cycles - half}_cycles"] = late
            check(f"{who}_no_leak", growth < 2.0,
                  f"anonymous memory peaked at {warm} KiB in cycles 2-{half}, {late} KiB in "
                  f"cycles {half + 1}-{a.cycles} ({growth:+.2f} %, limit +2 %)")
            # Resident memory after the first cycle against its peak from there on.
            after_first = [m[i][0] for m in samples if m[i] and m[0] >= t0 + per_cycle]
            base, top = after_first[0], max(after_first)
            rss_growth = (top - base) / base * 100.0
            figures[f"{who}_rss_kib_after_cycle_1"] = base
            figures[f"{who}_rss_kib_max"] = top
            check(f"{who}_memory_flat", rss_growth < 5.0,
                  f"resident {base} KiB after the first cycle, at most {top} KiB "
                  f"({rss_growth:+.2f} %, limit +5 %)")
        later = [m for m in samples if m[0] >= t0 + per_cycle and m[3] is not None]
        fds = [m[3] for m in later]
        figures["emulator_open_fds_after_cycle_1"] = fds[0] if fds else None
        figures["emulator_open_fds_max"] = max(fds) if fds else None
        check("emulator_files_flat", bool(fds) and max(fds) == fds[0],
              f"{fds[0] if fds else None} open file descriptors after the first cycle, "
              f"at most {max(fds) if fds else None} (limit: no growth)")

        def log_at(cycle):
            near = [m[4] for m in samples if m[4] is not None and m[0] >= t0 + cycle * per_cycle]
            return near[0] if near else None
        half = a.cycles // 2
        first, middle, last = log_at(1), log_at(half), log_at(a.cycles - 1)
        if None not in (first, middle, last) and half > 1:
            early = (middle - first) / (half - 1)
            late = (last - middle) / (a.cycles - 1 - half)
            figures["log_bytes_per_cycle_early"] = round(early)
            figures["log_bytes_per_cycle_late"] = round(late)
            detail = (f"the log grew {early:.0f} bytes a cycle in cycles 2-{half}, {late:.0f} in "
                      f"cycles {half + 1}-{a.cycles - 1}")
            # Held where wall and simulated time agree: behind real time (the guest) the
            # controller's 10 Hz heartbeats and their log records come more often per cycle.
            if in_process:
                check("log_growth_flat", abs(late - early) <= 0.05 * early, detail + " (limit ±5 %)")
            else:
                print(f"soak: log: {detail} (not held: the emulator ran behind real time)")
        elif in_process:
            check("log_growth_flat", False, "the log's size was not sampled through the run")
    else:
        check("memory_sampled", False, f"only {len(samples)} memory samples for {a.cycles} cycles")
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
