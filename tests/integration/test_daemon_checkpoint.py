"""SIGTERM during a conversion: scalestaind stops the running job at its next strip, puts it back in the queue
(event=job_checkpointed state=queued), exits 0, and after a restart on the same storage the job runs again and
completes with the derived series a daemon that was never interrupted writes (same UIDs, same data sets
but for the Series/Content Date and Time, which record when the series was first received).

A synthetic slide is sent with storescu to a daemon that pauses after every strip of a conversion
(jobs.strip_delay_ms), so that its job certainly runs for seconds; SIGTERM goes as soon as the job API says
running. A job that finished before the signal fails the test.
"""
import glob
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

JOB_TIMEOUT = 300
SETTINGS = ["jobs.stable_seconds=1", "jobs.threads_per_job=1", "processing.codec=j2k"]
# About 20 strips of 0.5 s each: ten seconds in which the job is running.
STRIP_DELAY = "jobs.strip_delay_ms=500"

# When a series was first received: the reference daemon received it at another time, so these differ.
RECEPTION_TIME = ("SeriesDate", "SeriesTime", "ContentDate", "ContentTime")


def derived_datasets(storage, job):
    """The derived data sets by path under the storage, without the attributes of reception time."""
    out = {}
    for uid in job["derived"]:
        for f in glob.glob(os.path.join(storage, "instances", "*", uid, "*.dcm")):
            ds = lib.read(f)
            for keyword in RECEPTION_TIME:
                if keyword in ds:
                    delattr(ds, keyword)
            out[os.path.relpath(f, storage)] = ds
    return out


def body(args, procs):
    lib.require_tools("storescu", "echoscu")
    work = lib.fresh_dir(args.work)
    files = lib.synth(args.cli, os.path.join(work, "synth"), 4000, 3000, "--seed", "9", "--codec", "jpeg",
                      "--threads", "2")
    series = {str(lib.read(files[0], pixels=False).SeriesInstanceUID)}

    # Reference: a daemon that is never interrupted.
    d = lib.Daemon(args, procs, os.path.join(work, "reference"), settings=SETTINGS)
    lib.storescu(d.dicom_port, files)
    reference = d.wait_jobs_finished(series, JOB_TIMEOUT).popitem()[1]
    d.stop()
    expected = derived_datasets(d.storage, reference)

    storage = os.path.join(work, "storage")
    d = lib.Daemon(args, procs, storage, settings=SETTINGS + [STRIP_DELAY])
    lib.storescu(d.dicom_port, files)

    def running():
        jobs = d.jobs()
        if any(j["state"] in ("done", "failed", "skipped") for j in jobs):
            lib.fail(f"the job ended before SIGTERM could interrupt it, despite {STRIP_DELAY}: {jobs}")
        return next((j for j in jobs if j["state"] == "running"), None)

    job = lib.wait_until(running, JOB_TIMEOUT, "the job to run", interval=0.05, log=d)
    code = d.stop()
    lib.check(not d.logged("event=job_finished"), "the job finished before SIGTERM interrupted it")
    lib.check(code == 0, f"scalestaind exited {code} after SIGTERM")
    lib.check(d.logged("event=job_checkpointed", "state=queued"), "no event=job_checkpointed state=queued")
    events = d.events()
    lib.check(events.index("job_checkpointed") < events.index("stopped"), "the job was checkpointed after stopped")

    d = lib.Daemon(args, procs, storage, settings=SETTINGS)
    rerun = d.wait_jobs_finished(series, JOB_TIMEOUT).popitem()[1]
    d.stop()
    # The checkpoint gives its attempt back: a shutdown is not the job's failure.
    lib.check(rerun["id"] == job["id"] and rerun["raw"]["attempts"] == 1 and rerun["raw"]["interruptions"] == 0,
              f"the rerun is not the checkpointed job, on the attempt the shutdown gave back: {rerun['raw']}")
    lib.check(rerun["derived"] == reference["derived"],
              f"derived series {rerun['derived']} differ from the reference {reference['derived']}")
    got = derived_datasets(storage, rerun)
    lib.check(sorted(got) == sorted(expected), f"derived files {sorted(got)} differ from {sorted(expected)}")
    for path in sorted(set(got) & set(expected)):
        lib.check(got[path] == expected[path], f"{path} differs from the reference beyond its reception time")
    print(f"job {job['id']} checkpointed at SIGTERM and completed after the restart, "
          f"{len(got)} derived instances as the reference's")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
