#!/usr/bin/python3
"""The daemon path, measured: C-STORE ingest throughput of scalestaind against DCMTK's storescp on the same
files, and the time from the last C-STORE response to the last derived instance acknowledged by a storescp
destination, against `scalestain convert` of the same slide plus jobs.stable_seconds.

Slides: tissue texture (`scalestain synth --texture tests/data/skimage_ihc.png --quality 95`, about 0.7 byte
per base pixel over its levels, as real scans), SIZE x SIZE, 256 px JPEG tiles; four of them (seeds 1-4, so
four series) for the ingest runs. Ingest: all files over 1 association, then over 4 at once (one storescu per
slide); scalestaind stores durably (fsync of file and folder, SQLite FULL) before each response, storescp
(+xa -od: every syntax it knows, into a folder) does not sync. Each figure is the median of RUNS runs.

Usage: tests/bench/daemon_bench.py [--size N (default 8192)] [--build DIR (default build)] [--runs N (3)]
"""
import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "integration"))
import daemon_testlib as lib  # noqa: E402

STABLE_SECONDS = 2
# DCMTK's tools leave Nagle's algorithm on unless TCP_NODELAY=1: storescp then answers each C-STORE about
# 45 ms late (its response waits for the sender's delayed ACK), which would measure the destination, not
# scalestaind. scalestaind sets it for itself; the tools get it here, as a PACS administrator sets it for a
# DCMTK-based receiver.
os.environ["TCP_NODELAY"] = "1"


def storescu_all(port, groups, ae):
    """Sends each group of files over its own association, all groups at once; returns the seconds taken."""
    t0 = time.monotonic()
    procs = [subprocess.Popen(["storescu", "-R", "-xy", "-aec", ae, "127.0.0.1", str(port), *files],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for files in groups]
    for p in procs:
        _, err = p.communicate(timeout=3600)
        if p.returncode != 0:
            sys.exit(f"storescu failed: {err.decode(errors='replace')}")
    return time.monotonic() - t0


def start_storescp(procs, port, out_dir):
    lib.LoggedProcess(procs, ["storescp", "+xa", "-aet", "BENCHSCP", "-od", out_dir, str(port)])
    lib.wait_until(lambda: lib.run(["echoscu", "-aec", "BENCHSCP", "127.0.0.1", str(port)], check=False).returncode == 0,
                   30, "storescp")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=8192)
    parser.add_argument("--build", default=os.path.join(here, "..", "..", "build"))
    parser.add_argument("--runs", type=int, default=3)
    opts = parser.parse_args()
    args = argparse.Namespace(cli=os.path.abspath(os.path.join(opts.build, "service", "scalestain")))
    args.daemon = os.path.join(os.path.dirname(args.cli), "scalestaind")
    texture = os.path.join(here, "..", "data", "skimage_ihc.png")
    work = tempfile.mkdtemp(prefix="scalestain-daemon-bench.")
    procs = lib.Processes()
    try:
        slides = []
        for seed in range(1, 5):
            out = os.path.join(work, f"slide{seed}")
            lib.run([args.cli, "synth", "--out", out, "--width", str(opts.size), "--height", str(opts.size),
                     "--texture", texture, "--quality", "95", "--seed", str(seed)], timeout=3600)
            slides.append(sorted(lib.dicom_files(out)))
        total = sum(os.path.getsize(f) for group in slides for f in group)
        print(f"slides: 4 x {opts.size}x{opts.size} tissue texture, {total / 2**20:.1f} MiB in "
              f"{sum(len(g) for g in slides)} instances; median of {opts.runs} runs")

        def ingest(target, groups):
            times = []
            for _ in range(opts.runs):
                storage = lib.fresh_dir(os.path.join(work, "storage"))
                if target == "scalestaind":
                    daemon = lib.Daemon(args, procs, storage, settings=["jobs.stable_seconds=3600"])
                    port, ae = daemon.dicom_port, daemon.ae_title
                else:
                    port, ae = lib.free_port(), "BENCHSCP"
                    start_storescp(procs, port, storage)
                times.append(storescu_all(port, groups, ae))
                procs.kill_all()
            return statistics.median(times)

        for label, groups in (("1 association", [[f for g in slides for f in g]]), ("4 associations", slides)):
            ours, theirs = ingest("scalestaind", groups), ingest("storescp", groups)
            print(f"ingest, {label}: scalestaind {total / 2**20 / ours:7.1f} MiB/s (fsync), storescp "
                  f"{total / 2**20 / theirs:7.1f} MiB/s (no sync): {theirs / ours:.2f}x storescp's throughput")

        # From the last C-STORE response to the last derived instance at a destination.
        slide = slides[0]
        convert_times = []
        for _ in range(opts.runs):
            out = lib.fresh_dir(os.path.join(work, "converted"))
            t0 = time.monotonic()
            lib.run([args.cli, "convert", "--quiet", "--stain", "H-DAB", "--channel", "dab", "--out", out, *slide], timeout=3600)
            convert_times.append(time.monotonic() - t0)
        convert_s = statistics.median(convert_times)
        latencies = []
        for _ in range(opts.runs):
            received = lib.fresh_dir(os.path.join(work, "received"))
            scp_port = lib.free_port()
            start_storescp(procs, scp_port, received)
            daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")),
                                settings=[f"jobs.stable_seconds={STABLE_SECONDS}", "destinations.bench.ae_title=BENCHSCP",
                                          "destinations.bench.host=127.0.0.1", f"destinations.bench.port={scp_port}"])
            storescu_all(daemon.dicom_port, [slide], daemon.ae_title)
            last_ack = time.monotonic()

            def delivered():
                with daemon.index() as db:
                    derived = db.execute("SELECT COUNT(*) FROM instances WHERE origin = 'derived'").fetchone()[0]
                return derived > 0 and daemon.metrics().get("scalestain_outbox_depth", 1) == 0 and \
                    len(lib.dicom_files(received)) >= derived
            lib.wait_until(delivered, 3600, "the derived series at the destination", interval=0.1)
            latencies.append(time.monotonic() - last_ack)
            procs.kill_all()
        latency = statistics.median(latencies)
        budget = (convert_s + STABLE_SECONDS) * 1.2
        print(f"last C-STORE response -> last derived instance at the destination: {latency:.2f} s; convert "
              f"{convert_s:.2f} s + jobs.stable_seconds {STABLE_SECONDS} s = {convert_s + STABLE_SECONDS:.2f} s "
              f"(target at most {budget:.2f} s: {'met' if latency <= budget else 'not met'})")
    finally:
        procs.kill_all()
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
