"""SIGTERM during a conversion: scalestaind stops the running job at its next strip, puts it back in the queue
(event=job_checkpointed state=queued), exits 0, and after a restart on the same storage the job runs again and
completes with the derived series a daemon that was never interrupted writes (same UIDs, same data sets
but for the Series/Content Date and Time, which record when the series was first received).

A synthetic slide large enough to take seconds with the slow lossless codec (processing.codec=j2k, one pixel
thread) is sent with storescu; SIGTERM goes as soon as the job API says running. If the conversion finishes
before the signal lands (a much faster machine), the test is skipped: nothing could be interrupted.
"""
import glob
import json
import os
import shutil
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402
from test_daemon_ingest import AE, Daemon, START_TIMEOUT, storescu  # noqa: E402

JOB_TIMEOUT = 300


def start(daemon_path, storage):
    d = Daemon(daemon_path, ["dicom.port=0", "http.port=0", f"dicom.ae_title={AE}", f"storage.path={storage}",
                             "storage.min_free_bytes=0", "jobs.stable_seconds=1", "jobs.threads_per_job=1",
                             "processing.codec=j2k"])
    if not d.ready.wait(START_TIMEOUT) or len(d.ports) != 2:
        print("FAIL: scalestaind did not report both ports; log:\n" + "\n".join(d.lines))
        d.stop()
        sys.exit(1)
    return d


def wait_state(d, states, timeout):
    deadline = time.time() + timeout
    while time.time() < deadline:
        jobs = json.loads(d.get("/api/v1/jobs"))["jobs"]
        if jobs and jobs[0]["state"] in states:
            return jobs[0]
        time.sleep(0.05)
    return None


# When a series was first received: the reference daemon received it at another time, so these differ.
RECEPTION_TIME = ("SeriesDate", "SeriesTime", "ContentDate", "ContentTime")


def derived_datasets(storage, job):
    """The derived data sets by path under the storage, without the attributes of reception time."""
    import pydicom
    out = {}
    for uid in job["derived_series"]:
        for f in glob.glob(os.path.join(storage, "instances", "*", uid, "*.dcm")):
            ds = pydicom.dcmread(f)
            for keyword in RECEPTION_TIME:
                if keyword in ds:
                    delattr(ds, keyword)
            out[os.path.relpath(f, storage)] = ds
    return out


def main():
    args = lib.parse_args()
    lib.require_modules()
    daemon_path = lib.daemon_path(args.cli)
    if not shutil.which("storescu"):
        lib.skip("storescu not installed (dcmtk)")
    work = lib.fresh_dir(args.work)
    synth = os.path.join(work, "synth")
    lib.run_cli(args.cli, "synth", "--out", synth, "--width", "10000", "--height", "8000", "--seed", "9",
                "--codec", "jpeg", "--threads", "2")
    files = sorted(glob.glob(os.path.join(synth, "*.dcm")))
    fail = lib.Failures()

    # Reference: a daemon that is never interrupted.
    reference_storage = os.path.join(work, "reference")
    d = start(daemon_path, reference_storage)
    try:
        fail.check(storescu(d.ports["dicom"], files, True).returncode == 0, "storescu to the reference daemon failed")
        reference = wait_state(d, ("done", "failed"), JOB_TIMEOUT)
    finally:
        d.stop()
    if not reference or reference["state"] != "done":
        print(f"FAIL: the reference job did not finish: {reference}")
        sys.exit(1)
    expected = derived_datasets(reference_storage, reference)

    storage = os.path.join(work, "storage")
    d = start(daemon_path, storage)
    try:
        fail.check(storescu(d.ports["dicom"], files, True).returncode == 0, "storescu failed")
        running = wait_state(d, ("running", "done"), JOB_TIMEOUT)
    finally:
        code = d.stop()
    if running and running["state"] == "done" or d.logged("event=job_finished"):
        lib.skip("the conversion finished before SIGTERM could interrupt it")
    fail.check(running is not None, "the job never ran")
    fail.check(code == 0, f"scalestaind exited {code} after SIGTERM")
    fail.check(d.logged("event=job_checkpointed", "state=queued"), "no event=job_checkpointed state=queued")
    events = d.events()
    fail.check(events.index("job_checkpointed") < events.index("stopped"), "the job was checkpointed after stopped")

    d = start(daemon_path, storage)
    try:
        job = wait_state(d, ("done", "failed"), JOB_TIMEOUT)
    finally:
        d.stop()
    fail.check(job is not None and job["state"] == "done", f"the checkpointed job did not complete: {job}")
    if job:
        # The checkpoint gives its attempt back: a shutdown is not the job's failure.
        fail.check(job["id"] == running["id"] and job["attempts"] == 1,
                   f"the rerun is not the checkpointed job, on the attempt the shutdown gave back: {job}")
        fail.check(job["derived_series"] == reference["derived_series"],
                   f"derived series {job['derived_series']} differ from the reference {reference['derived_series']}")
        got = derived_datasets(storage, job)
        fail.check(sorted(got) == sorted(expected), f"derived files {sorted(got)} differ from {sorted(expected)}")
        for path in sorted(set(got) & set(expected)):
            fail.check(got[path] == expected[path], f"{path} differs from the reference beyond its reception time")
    fail.finish()


if __name__ == "__main__":
    main()
