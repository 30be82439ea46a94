"""Record the CPU seconds of every `jamming` job of a workflow run (for the cost model).

    python tests/cluster/job_cpu.py RUN_DIR PID OUT.tsv

Polls /proc twice a second while process PID (the run's snakemake, or a script around
it) lives: for every process whose working directory is under RUN_DIR and whose command
is `.../bin/jamming ...`, its utime + stime (cumulative, so a job's last poll is its
CPU time to within half a second) and peak RSS. Writes OUT.tsv (pid, start, end, cpu_s,
rss_mb, args) every 30 s and at the end; `jamming cluster-estimate --measured RUN_DIR
--jobs OUT.tsv` reads it. Linux only; reads nothing but /proc.
"""

from __future__ import annotations

import os
import sys
import time


def main(root: str, watch: int, out: str) -> None:
    tick = os.sysconf("SC_CLK_TCK")
    page_mb = os.sysconf("SC_PAGE_SIZE") / 2**20
    seen: dict[int, dict] = {}
    last = 0.0
    while True:
        for pid in filter(str.isdigit, os.listdir("/proc")):
            try:
                if not os.readlink(f"/proc/{pid}/cwd").startswith(root):
                    continue
                with open(f"/proc/{pid}/cmdline") as fh:
                    args = fh.read().split("\0")
                if not any(a.endswith("bin/jamming") for a in args[:2]):
                    continue
                with open(f"/proc/{pid}/stat") as fh:
                    stat = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue  # the process ended between the listing and the read
            now = time.time()
            cpu = (int(stat[11]) + int(stat[12])) / tick
            job = seen.setdefault(
                int(pid),
                {"start": now, "rss": 0.0, "args": " ".join(a for a in args[2:] if a)[:300]},
            )
            job.update(cpu=cpu, end=now, rss=max(job["rss"], int(stat[21]) * page_mb))
        if time.time() - last > 30:
            _dump(seen, out)
            last = time.time()
        try:
            os.kill(watch, 0)
        except OSError:
            _dump(seen, out)
            return
        time.sleep(0.5)


def _dump(seen: dict[int, dict], out: str) -> None:
    with open(out + ".tmp", "w") as fh:
        fh.write("pid\tstart\tend\tcpu_s\trss_mb\targs\n")
        for pid, r in sorted(seen.items(), key=lambda kv: kv[1]["start"]):
            fh.write(
                f"{pid}\t{r['start']:.1f}\t{r['end']:.1f}\t{r['cpu']:.2f}\t{r['rss']:.0f}\t{r['args']}\n"
            )
    os.replace(out + ".tmp", out)


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit("usage: job_cpu.py RUN_DIR PID OUT.tsv")
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3])
