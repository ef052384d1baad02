"""Update latency of the designer, measured in the browser (issue 13: <= 100 ms at p95 is the goal).

    python bench/designer_latency.py [--moves 200] [--rig mcgill-2015] [--screenshots docs] [--in-process]

Starts ``maglab designer --rig RIG`` as a user would (a subprocess; its first stdout line is the URL), opens it in
Debian's headless chromium (Playwright, executable /usr/bin/chromium), sets Method B with Table 4.1's Ks = 80,
k = 3, omega2 = 490 on the rig's plant at its gap (1,000 frequency points, a 2,000-sample step: the page's
defaults), then moves the Ks slider ``--moves`` times (one move, wait for the redraw, the next). The latency of a
move is the page's own measure: from the slider's input event to the end of the redraw (request, analysis,
JSON, every plot). Prints p50/p95/max (and the server's share, from its Server-Timing header: wall time and the
request thread's CPU time, the figure that a loaded machine disturbs least), then a burst of 20 moves fired in
one task (coalescing: how many requests they cost, 2 when the page merges them), and writes screenshots (the designer; the
designer after a twin run) into ``--screenshots``.
"""

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time

from playwright.sync_api import sync_playwright

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
SETTLED = "n => { const s = window.maglabDesigner; return s.updates > n && !s.inFlight && !s.dirty; }"
# Ks slider positions (log slider 1..5000 over 1000 steps): 480..560 is Ks = 59..118, inside the Nyquist range.
POSITIONS = list(range(480, 561, 4))
KS_MIN, KS_MAX = 1.0, 5000.0   # the Ks slider's range (maglab.web.families.METHOD_B)


BURST = ("positions => { const el = document.querySelector('input[type=range][data-param=ks]'); "
         "for (const p of positions) { el.value = p; el.dispatchEvent(new Event('input')); } }")


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q * (len(ordered) - 1))))]


def settle(page, before):
    page.wait_for_function(SETTLED, arg=before, timeout=120000)


def move_ks(page, position):
    page.evaluate("p => { const el = document.querySelector('input[type=range][data-param=ks]'); el.value = p; "
                  "el.dispatchEvent(new Event('input')); }", position)


def in_process(moves, rig_name):
    """The server's work for the same Ks moves without HTTP or browser: ``DesignerSession.evaluate`` and the
    packed JSON bytes the page asks for, in this process with BLAS single-threaded (as the server runs it).
    Returns (wall ms, CPU ms) lists."""
    from threadpoolctl import threadpool_limits

    from maglab.rig import load_rig
    from maglab.web.api import DesignerSession
    from maglab.web.server import json_bytes

    session = DesignerSession(load_rig(rig_name))
    request = {"family": "bmethod", "params": {"ks": 80.0, "omega2_rad_s": 490.0, "k": 3}, "arrays": "base64"}
    wall, cpu = [], []
    with threadpool_limits(limits=1, user_api="blas"):
        json_bytes(session.evaluate(request), True)
        for i in range(moves):
            ks = KS_MIN * (KS_MAX / KS_MIN) ** (POSITIONS[i % len(POSITIONS)] / 1000)   # the page's log slider
            started, cpu_started = time.perf_counter(), time.thread_time()
            json_bytes(session.evaluate({**request, "params": {**request["params"], "ks": round(ks, 5)}}), True)
            wall.append(1e3 * (time.perf_counter() - started))
            cpu.append(1e3 * (time.thread_time() - cpu_started))
    return wall, cpu


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--moves", type=int, default=200)
    parser.add_argument("--rig", default="mcgill-2015")
    parser.add_argument("--screenshots", default="docs", help="folder for designer.png, designer-twin.png")
    parser.add_argument("--in-process", action="store_true", help="time the server's work only (no browser)")
    args = parser.parse_args()
    if args.in_process:
        wall, cpu = in_process(args.moves, args.rig)
        print(f"in process, {len(wall)} Ks moves (evaluate + packed JSON; load average {os.getloadavg()[0]:.1f}): "
              f"wall p50 {statistics.median(wall):.1f} ms, p95 {percentile(wall, 0.95):.1f} ms, max {max(wall):.1f} ms"
              f"; CPU p50 {statistics.median(cpu):.1f} ms, p95 {percentile(cpu, 0.95):.1f} ms")
        return
    proc = subprocess.Popen([sys.executable, "-m", "maglab", "designer", "--rig", args.rig],
                            stdout=subprocess.PIPE, text=True, env=os.environ.copy())
    try:
        url = proc.stdout.readline().strip()
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1500, "height": 1250})
            page.goto(url)
            settle(page, 0)
            for name, value in (("ks", 80), ("omega2_rad_s", 490), ("k", 3)):
                before = page.evaluate("window.maglabDesigner.updates")
                page.fill(f"input[type=number][data-param={name}]", str(value))
                settle(page, before)
            latencies, server, cpu = [], [], []
            for i in range(args.moves):
                before = page.evaluate("window.maglabDesigner.updates")
                move_ks(page, POSITIONS[i % len(POSITIONS)])
                settle(page, before)
                latencies.append(page.evaluate("window.maglabDesigner.latencies.at(-1)"))
                server.append(page.evaluate("window.maglabDesigner.serverTimes.at(-1)"))
                cpu.append(page.evaluate("window.maglabDesigner.serverCpu.at(-1)"))
            errors = page.evaluate("window.maglabDesigner.errors")
            before = page.evaluate("window.maglabDesigner.updates")
            page.evaluate(BURST, POSITIONS[:20])
            settle(page, before)
            burst = page.evaluate("window.maglabDesigner.updates") - before
            for name, value in (("ks", 80), ("marker_w_rad_s", 120)):
                before = page.evaluate("window.maglabDesigner.updates")
                page.fill(f"input[type=number][data-param={name}]", str(value))
                settle(page, before)
            os.makedirs(args.screenshots, exist_ok=True)
            page.screenshot(path=os.path.join(args.screenshots, "designer.png"), full_page=True)
            page.click("#twin")
            page.wait_for_selector("[data-metric=twin_settling_time_2pct_s]", timeout=300000)
            page.screenshot(path=os.path.join(args.screenshots, "designer-twin.png"), full_page=True)
            browser.close()
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores; Python "
          f"{platform.python_version()}; rig {args.rig}; Method B Ks = 59..118, k = 3, omega2 = 490; "
          "1000 frequency points, 2000-sample step")
    print(f"{len(latencies)} slider moves (errors: {errors}): p50 {statistics.median(latencies):.0f} ms, "
          f"p95 {percentile(latencies, 0.95):.0f} ms, max {max(latencies):.0f} ms")
    print(f"  of which the server (request to JSON bytes, its Server-Timing): p50 {statistics.median(server):.0f} ms, "
          f"p95 {percentile(server, 0.95):.0f} ms; its CPU time p50 {statistics.median(cpu):.0f} ms, "
          f"p95 {percentile(cpu, 0.95):.0f} ms")
    print(f"load average during the run: {os.getloadavg()[0]:.1f} (1 min)")
    print(f"burst of 20 moves fired at once: {burst} requests (coalesced, never queued)")


if __name__ == "__main__":
    main()
