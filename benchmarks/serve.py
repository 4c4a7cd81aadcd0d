"""Live-view latency benchmark: moves sent to ``pcm serve`` over its WebSocket, answered.

Starts ``pcm serve --port 0`` (the built-in prototype) as a separate process on
loopback, connects as a browser tab would, and sends 200 inverse-kinematics moves along
a path (a circle of 20 mm radius at z = 400 mm with a 5 deg tilt that turns with it),
each sent when the previous answer has arrived, as the page does. A round trip is from
sending a move to having decoded its answer (rods, lengths, tensions, verdicts, the
Jacobian's condition number). Reports the median round trip (``median_roundtrip_ms``:
the median over --runs runs of each run's median), the 90th percentile and the
server's own time per answer (``solve_ms``), after a warm-up path. Checks: every answer
is ``ok``, and the last one's lengths equal a fresh ``design.inverse`` at that pose
within 1e-6 mm; the server stops cleanly on SIGINT.

    python benchmarks/serve.py [--json] [--runs 5] [--quick] [--moves 200]
"""

from __future__ import annotations

import asyncio
import json
import signal
import subprocess
import sys
import time

import numpy as np

import pcm

from _common import parse, parser, report, spread, spread_text


def path(moves: int) -> list[dict]:
    """The moves (pcm.app.live messages) of one run."""
    out = []
    for k in range(moves):
        a = 2 * np.pi * k / moves
        out.append({"type": "ik", "id": k,
                    "position_mm": [20 * np.cos(a), 20 * np.sin(a), 400.0],
                    "rotation_deg": [5 * np.cos(a), 5 * np.sin(a), 0.0]})
    return out


def start_server():
    proc = subprocess.Popen([sys.executable, "-m", "pcm.app.cli", "serve", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if "http://" not in line:
        proc.kill()
        raise SystemExit(f"pcm serve did not start: {line!r} {proc.stderr.read()[-2000:]}")
    url = line.split("http://", 1)[1].split("/", 1)[0]
    return proc, f"ws://{url}/ws"


async def measure(url, moves, runs):
    """(per-run median round trips ms, 90th percentiles, server medians, last reply or
    the first reply that was not ok, all ok)."""
    from websockets.asyncio.client import connect

    async with connect(url, max_size=None) as ws:
        async def run():
            times, inner, reply = [], [], None
            for msg in moves:
                t0 = time.perf_counter()
                await ws.send(json.dumps(msg))
                reply = json.loads(await ws.recv())
                times.append(time.perf_counter() - t0)
                inner.append(reply.get("solve_ms", float("nan")))
                if reply.get("status") != "ok" or reply.get("id") != msg["id"]:
                    return None, None, reply
            return np.array(times) * 1e3, np.array(inner), reply

        await run()                                     # warm-up: the same path once
        medians, p90s, server, last = [], [], [], None
        for _ in range(runs):
            times, inner, last = await run()
            if times is None:
                return medians, p90s, server, last, False
            medians.append(float(np.median(times)))
            p90s.append(float(np.percentile(times, 90)))
            server.append(float(np.median(inner)))
        return medians, p90s, server, last, True


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--moves", type=int, default=200, help="moves per run")
    args = parse(p)
    moves = path(20 if args.quick else args.moves)
    proc, url = start_server()
    try:
        medians, p90s, server, last, all_ok = asyncio.run(measure(url, moves, args.runs))
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            code = proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = None
    err = float("nan")
    if all_ok and last is not None:
        d = pcm.load_design()
        m = moves[-1]
        ref = d.inverse(np.array(m["position_mm"]) * 1e-3,
                        np.radians(m["rotation_deg"])).check()
        err = float(np.abs(np.array(last["frame"]["pose"]["lengths_mm"])
                           - ref.lengths * 1e3).max())
    ok = all_ok and err <= 1e-6 and code == 0
    rt = spread(medians)["median"] if medians else float("nan")
    result = {"benchmark": "serve", "moves": len(moves), "median_roundtrip_ms": rt,
              "median_roundtrip_ms_spread": spread(medians) if medians else None,
              "p90_roundtrip_ms_spread": spread(p90s) if p90s else None,
              "server_solve_ms": spread(server)["median"] if server else float("nan"),
              "server_solve_ms_spread": spread(server) if server else None,
              "largest_length_error_mm": err, "clean_stop": code == 0,
              "last_reply": None if all_ok else last}
    lines = [f"pcm serve, prototype, {len(moves)} IK moves over a WebSocket on loopback",
             f"round trip (ms): {spread_text(medians, '.2f')}" if medians else
             "round trip: no complete run",
             f"90th percentile (ms): {spread_text(p90s, '.2f')}" if p90s else "",
             f"server time per answer (ms): {spread_text(server, '.2f')}" if server else "",
             f"last answer against a fresh IK: {err:.2g} mm (limit 1e-6); clean stop on "
             f"SIGINT: {code == 0}"]
    report(args, result, [x for x in lines if x], ok)


if __name__ == "__main__":
    main()
