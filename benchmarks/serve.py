"""Live-view benchmark: moves sent to ``pcm serve`` over its WebSocket, answered, and
the server under load.

Starts ``pcm serve --port 0 --max-jobs 2`` (the built-in prototype) as a separate
process on loopback, connects as a browser tab would (with the token it prints), and
sends 200 inverse-kinematics moves along a path (a circle of 20 mm radius at z = 400 mm
with a 5 deg tilt that turns with it), each sent when the previous answer has arrived,
as the page does. A round trip is from sending a move to having decoded its answer
(rods, lengths, tensions, verdicts, the Jacobian's condition number). Reports the median
round trip (``median_roundtrip_ms``: the median over --runs runs of each run's median),
the 90th percentile and the server's own time per answer (``solve_ms``), after a warm-up
path. Checks: every answer is ``ok``, and the last one's lengths equal a fresh
``design.inverse`` at that pose within 1e-6 mm; the server stops cleanly on SIGINT.

Then the load (issue 33), on the same server: ``--clients`` clients (default 6) each
send moves back to back for ``--seconds`` (default 5): ``load``'s messages per second
in all, the median and 99th percentile round trip and the server's resident memory
(MB, /proc). And the hostile scenario: six clients each start a 5,000-frame simulation
(two run, four are told busy; with ``--max-jobs 6`` all six run) and disconnect
``--linger`` s later (default 15) while a seventh moves; ``abandon`` gives the seventh's
slowest answer (ms, limit 500) during the 2 s after, the server's CPU use for 1 s from
2 s after (s per s, limit 0.05: no work left running) and its memory idle before and 2 s
after (MB, limit: within 100).

    python benchmarks/serve.py [--json] [--runs 5] [--quick] [--moves 200]
                               [--clients 6] [--seconds 5] [--linger 15] [--max-jobs 2]
"""

from __future__ import annotations

import asyncio
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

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


def start_server(max_jobs=2):
    """(process, its WebSocket URL with the token)."""
    proc = subprocess.Popen([sys.executable, "-m", "pcm.app.cli", "serve", "--port", "0",
                             "--max-jobs", str(max_jobs), "--max-connections", "16"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if "?token=" not in line:
        proc.kill()
        raise SystemExit(f"pcm serve did not start: {line!r} {proc.stderr.read()[-2000:]}")
    base, token = line.split(" on ", 1)[1].split()[0].split("/?token=")
    return proc, f"{base.replace('http://', 'ws://')}/ws?token={token}"


def proc_stats(pid) -> tuple[float, float]:
    """(CPU seconds so far, resident memory MB) of process ``pid`` (Linux /proc; nan
    elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        status = Path(f"/proc/{pid}/status").read_text().splitlines()
    except OSError:
        return math.nan, math.nan
    rss = next(int(x.split()[1]) for x in status if x.startswith("VmRSS:")) / 1024
    return (int(fields[11]) + int(fields[12])) / 100.0, rss


def simulation(frames: int) -> dict:
    head = "time_s," + ",".join(f"L{i}_mm" for i in range(1, 7))
    csv = (f"{head}\n0,{','.join(['406'] * 6)}\n"
           f"{frames * 0.01},{','.join(['410'] * 3 + ['406'] * 3)}\n")
    return {"type": "simulate", "kind": "lengths", "csv": csv, "dt_s": 0.01}


async def load(url, clients, seconds, pid):
    """Clients sending moves back to back: messages/s, median and p99 round trip (ms),
    the server's memory (MB) at the end."""
    from websockets.asyncio.client import connect

    async def client(c):
        times = []
        async with connect(url, max_size=None) as ws:
            t_end = time.perf_counter() + seconds
            k = 0
            while time.perf_counter() < t_end:
                a = 0.1 * k + c
                msg = {"type": "ik", "id": k, "rotation_deg": [0, 0, 0],
                       "position_mm": [15 * np.cos(a), 15 * np.sin(a), 400.0]}
                t0 = time.perf_counter()
                await ws.send(json.dumps(msg))
                reply = json.loads(await ws.recv())
                times.append(time.perf_counter() - t0)
                if reply.get("status") != "ok":
                    raise SystemExit(f"load: a move was not ok: {reply}")
                k += 1
        return times

    t0 = time.perf_counter()
    per = await asyncio.gather(*(client(c) for c in range(clients)))
    wall = time.perf_counter() - t0
    times = np.concatenate([np.array(t) for t in per]) * 1e3
    return {"clients": clients, "seconds": wall, "messages": int(times.size),
            "messages_per_s": times.size / wall, "median_ms": float(np.median(times)),
            "p99_ms": float(np.percentile(times, 99)), "rss_mb": proc_stats(pid)[1]}


async def abandon(url, pid, frames=5000, linger=0.0):
    """Six clients start ``frames``-frame simulations and disconnect; a seventh moves
    for 2 s meanwhile. The seventh's slowest answer, CPU use 2..3 s after, the time
    memory idle, while they run and after (MB)."""
    from websockets.asyncio.client import connect
    async with connect(url, max_size=None) as ws:          # warm: a short simulation
        await ws.send(json.dumps(simulation(20)))
        while json.loads(await ws.recv())["type"] == "progress":
            pass
    await asyncio.sleep(1.0)
    _, idle = proc_stats(pid)
    six = [await connect(url, max_size=None) for _ in range(6)]
    for ws in six:
        await ws.send(json.dumps(simulation(frames)))
    started = [json.loads(await ws.recv())["type"] for ws in six]
    t_end = time.perf_counter() + linger          # the six read their progress a while
    while time.perf_counter() < t_end:
        await asyncio.sleep(0.05)
        for ws in six:
            try:
                while True:
                    await asyncio.wait_for(ws.recv(), 0.001)
            except (asyncio.TimeoutError, TimeoutError):
                pass
    _, peak = proc_stats(pid)
    for ws in six:
        await ws.close()
    gone = time.perf_counter()
    worst, moves = 0.0, 0
    async with connect(url, max_size=None) as ws:
        while time.perf_counter() - gone < 2.0:
            t0 = time.perf_counter()
            await ws.send(json.dumps({"type": "ik", "id": moves, "rotation_deg": [0, 0, 0],
                                      "position_mm": [5 * math.cos(moves), 0, 400.0]}))
            reply = json.loads(await ws.recv())
            worst = max(worst, time.perf_counter() - t0)
            if reply.get("status") != "ok":
                raise SystemExit(f"abandon: the seventh client's move: {reply}")
            moves += 1
    # from 2 s after, and after the seventh's own close has been handled
    await asyncio.sleep(max(0.2, gone + 2.0 - time.perf_counter()))
    t2, (cpu2, rss2) = time.perf_counter(), proc_stats(pid)
    await asyncio.sleep(1.0)
    t3, after = time.perf_counter(), proc_stats(pid)
    return {"started": started, "linger_s": linger, "seventh_moves": moves,
            "seventh_worst_ms": 1e3 * worst,
            "cpu_s_per_s_2s_after": (after[0] - cpu2) / (t3 - t2),
            "idle_rss_mb": idle, "peak_rss_mb": peak, "rss_mb_2s_after": rss2,
            "rss_mb_3s_after": after[1]}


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
    p.add_argument("--clients", type=int, default=6, help="clients of the load run")
    p.add_argument("--seconds", type=float, default=5.0, help="length of the load run (s)")
    p.add_argument("--max-jobs", type=int, default=2,
                   help="pcm serve --max-jobs (default 2, its own; 6: all six run)")
    p.add_argument("--linger", type=float, default=15.0,
                   help="seconds the six simulations run before their clients leave")
    args = parse(p)
    moves = path(20 if args.quick else args.moves)
    proc, url = start_server(args.max_jobs)
    try:
        medians, p90s, server, last, all_ok = asyncio.run(measure(url, moves, args.runs))
        loaded = asyncio.run(load(url, args.clients, 1.0 if args.quick else args.seconds,
                                  proc.pid))
        left = asyncio.run(abandon(url, proc.pid, 200 if args.quick else 5000,
                                   0.0 if args.quick else args.linger))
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
    ok = all_ok and err <= 1e-6 and code == 0 and left["seventh_worst_ms"] < 500
    if not args.quick:       # a 200-frame run may end before its clients leave
        ok = ok and left["cpu_s_per_s_2s_after"] < 0.05 and \
            left["rss_mb_2s_after"] - left["idle_rss_mb"] < 100
    rt = spread(medians)["median"] if medians else float("nan")
    result = {"benchmark": "serve", "moves": len(moves), "median_roundtrip_ms": rt,
              "median_roundtrip_ms_spread": spread(medians) if medians else None,
              "p90_roundtrip_ms_spread": spread(p90s) if p90s else None,
              "server_solve_ms": spread(server)["median"] if server else float("nan"),
              "server_solve_ms_spread": spread(server) if server else None,
              "largest_length_error_mm": err, "clean_stop": code == 0,
              "load": loaded, "abandon": left,
              "last_reply": None if all_ok else last}
    lines = [f"pcm serve, prototype, {len(moves)} IK moves over a WebSocket on loopback",
             f"round trip (ms): {spread_text(medians, '.2f')}" if medians else
             "round trip: no complete run",
             f"90th percentile (ms): {spread_text(p90s, '.2f')}" if p90s else "",
             f"server time per answer (ms): {spread_text(server, '.2f')}" if server else "",
             f"last answer against a fresh IK: {err:.2g} mm (limit 1e-6); clean stop on "
             f"SIGINT: {code == 0}",
             f"load: {loaded['clients']} clients, {loaded['messages_per_s']:.0f} moves/s in "
             f"all, round trip median {loaded['median_ms']:.1f} ms, p99 "
             f"{loaded['p99_ms']:.1f} ms; server memory {loaded['rss_mb']:.0f} MB",
             f"six clients start {200 if args.quick else 5000}-frame simulations "
             f"({', '.join(left['started'])}) and leave {left['linger_s']:g} s later: a "
             f"seventh's slowest answer "
             f"{left['seventh_worst_ms']:.0f} ms over {left['seventh_moves']} moves (limit "
             f"500); CPU 2-3 s after {left['cpu_s_per_s_2s_after']:.3f} s/s (limit 0.05); "
             f"memory {left['idle_rss_mb']:.0f} MB idle, {left['peak_rss_mb']:.0f} MB "
             f"running, {left['rss_mb_2s_after']:.0f} MB 2 s after (limit +100)"]
    report(args, result, [x for x in lines if x], ok)


if __name__ == "__main__":
    main()
