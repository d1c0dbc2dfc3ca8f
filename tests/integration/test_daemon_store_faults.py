"""scalestaind and its store under faults that are not a slide's: each part starts its own daemon(s).

(a) two daemons on one store: while a first daemon receives a burst by C-STORE, a second one is started on
    the same storage.path. It must exit at start with a non-zero code and one log line naming the first
    one's PID and the lock file (storage.path/scalestaind.lock), touching nothing: every instance the burst
    sent is acknowledged and stored by the first daemon, which goes on working (one more instance is stored
    after the second one exited).
(b) a full disk during a conversion: while a job converts a slide, the daemon's file size limit is lowered
    to 1 MiB (RLIMIT_FSIZE, SIGXFSZ ignored: writes past it fail with EFBIG, as on a full disk), so the
    derived files (uncompressed, several MiB) and the index's pages past that size cannot be written. With
    jobs.max_attempts = 1 the job would fail at its first such error; instead it goes back to the queue with
    no attempt spent (counted by scalestain_job_fault_retries_total), /readyz is not ready with
    "storage fault: ...", and scalestain_storage_fault is 1. Once the limit is lifted the job finishes done with 1 attempt, /readyz is
    ready and the fault gauge is 0.
(c) SIGTERM while draining: two series are queued, one worker converts the first one slowly
    (jobs.strip_delay_ms: a few seconds a job, well within the 10 s a DICOM stop lets associations finish)
    and an idle DICOM association keeps the DICOM port draining after SIGTERM, long enough for a daemon
    whose workers went on to finish the first job and start the second. The running job is checkpointed
    back to queued and the second job is never started: no job_started or job_finished line after the
    signal, both jobs queued in the index, the second with no attempt and no start time.
(d) a storage that refuses writes during a conversion: the daemon runs as user nobody (root ignores
    permission bits) on a store it owns; while a job converts, the folders its derived files are written to
    (its staging folder in tmp/ and the folders in it) are made read-only (chmod 0555), so creating or
    renaming them fails with "Permission denied", at every retry until they are writable again. As in (b) the
    job is postponed, never failed (jobs.max_attempts = 1), /readyz names the fault, and once the folder is
    writable again the job finishes done with 1 attempt.
"""
import json
import os
import resource
import signal
import socket
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402
import dicom_ul  # noqa: E402

NO_JOBS = "jobs.stable_seconds=3600"
JOB_TIMEOUT = 240
FSIZE_LIMIT = 1 << 20


def part_a_two_daemons(args, procs, work):
    storage = lib.fresh_dir(os.path.join(work, "a-storage"))
    from pydicom.uid import generate_uid
    files = lib.uid_copies(os.path.join(args.data, "dicom", "w2d_raw.dicom"), os.path.join(work, "a-burst"), 12,
                           series_uid=generate_uid(prefix="1.2.826.0.1.3680043.8.498."))
    first = lib.Daemon(args, procs, storage, settings=[NO_JOBS])
    sender = lib.LoggedProcess(procs, ["storescu", "-R", "-aet", "E2ELOCK", "-aec", first.ae_title, "127.0.0.1",
                                       str(first.dicom_port), *files])
    second = lib.LoggedProcess(procs, lib.daemon_command(args, storage, lib.free_port(), [NO_JOBS]))
    try:
        code = second.proc.wait(timeout=60)
    except Exception:
        lib.fail("the second daemon on the same store did not exit; log:\n" + second.log())
    second._reader.join(timeout=5)
    lock = os.path.join(storage, "scalestaind.lock")
    if code == 0:
        lib.fail("the second daemon on the same store exited 0; log:\n" + second.log())
    naming = [line for line in second.lines if f"process {first.proc.pid}" in line and lock in line]
    if len(naming) != 1:
        lib.fail(f"expected one log line naming PID {first.proc.pid} and {lock}; log:\n" + second.log())
    if any("store_recovered" in line or "dicom_listening" in line for line in second.lines):
        lib.fail("the second daemon went past the lock; log:\n" + second.log())
    if sender.proc.wait(timeout=120) != 0:
        lib.fail("storescu's burst to the first daemon failed; its output:\n" + sender.log() +
                 "\nfirst daemon:\n" + first.log())
    print(f"(a) second daemon exited {code}: {naming[0].strip()}")

    late = lib.uid_copies(os.path.join(args.data, "dicom", "w2d_raw.dicom"), os.path.join(work, "a-late"), 1)
    lib.storescu(first.dicom_port, late)
    with first.index() as db:
        stored = {r[0] for r in db.execute("SELECT sop_instance_uid FROM instances")}
    for f in files + late:
        sop = str(lib.read(f, pixels=False).SOPInstanceUID)
        if sop not in stored:
            lib.fail(f"{os.path.basename(f)} ({sop}) was sent to the first daemon but is not stored")
    with open(lock) as f:
        holder = f.read().strip()
    if holder != str(first.proc.pid):
        lib.fail(f"the lock file holds '{holder}', not the first daemon's PID {first.proc.pid}")
    if first.stop() != 0:
        lib.fail("the first daemon did not exit 0 after SIGTERM")
    print(f"(a) the first daemon stored all {len(files) + 1} instances")


def ignore_sigxfsz():
    # Writes past the file size limit then fail with EFBIG instead of killing the daemon.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)


def set_file_size_limit(pid, limit):
    resource.prlimit(pid, resource.RLIMIT_FSIZE, (limit, resource.RLIM_INFINITY))


def readyz(daemon):
    status, body = daemon.http("/readyz")
    return status, json.loads(body)


def part_b_full_disk(args, procs, work):
    slide = lib.synth(args.cli, os.path.join(work, "b-slide"), 4096, 4096, "--seed", "5", "--tile", "512")
    series = str(lib.read(slide[0], pixels=False).SeriesInstanceUID)
    storage = lib.fresh_dir(os.path.join(work, "b-storage"))
    daemon = lib.Daemon(args, procs, storage, preexec_fn=ignore_sigxfsz,
                        settings=["jobs.stable_seconds=1", "jobs.threads_per_job=1", "jobs.max_attempts=1",
                                  # Derived files far above the limit, whatever the slide compresses to.
                                  "processing.codec=uncompressed",
                                  "jobs.fault_retry_initial_seconds=1", "jobs.fault_retry_max_seconds=2"])
    lib.storescu(daemon.dicom_port, slide)
    set_file_size_limit(daemon.proc.pid, FSIZE_LIMIT)
    job, reason = wait_storage_fault(daemon, series, 2)
    print(f"(b) during the fault: job {job['state']} with {job['raw']['attempts']} attempt(s); /readyz: {reason}")
    set_file_size_limit(daemon.proc.pid, resource.RLIM_INFINITY)
    retries = wait_fault_cleared(daemon, series)
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")
    print(f"(b) after the fault: job done with 1 attempt after {retries:.0f} postponed run(s), /readyz ready")


def wait_storage_fault(daemon, series, faults):
    """Waits until `faults` runs of the series' job met a storage fault, failing at once if the job failed."""
    def faulted():
        failed = [j for j in daemon.jobs() if j["series"] == series and j["state"] == "failed"]
        if failed:
            lib.fail(f"the storage fault failed the job: {failed[0]['error']}")
        m = daemon.metrics()
        return m.get("scalestain_job_fault_retries_total", 0) >= faults and m.get("scalestain_storage_fault") == 1
    lib.wait_until(faulted, JOB_TIMEOUT, f"{faults} storage faults of the job", log=daemon)
    status, ready = readyz(daemon)
    reasons = [f["reason"] for f in ready.get("failing", [])]
    if status != 503 or not any(r.startswith("storage fault: ") and " since " in r for r in reasons):
        lib.fail(f"/readyz answered {status} {ready} during the storage fault")
    jobs = [j for j in daemon.jobs() if j["series"] == series]
    if len(jobs) != 1 or jobs[0]["state"] == "failed" or jobs[0]["raw"]["attempts"] > 1:
        lib.fail(f"the storage fault spent the job's attempts: {jobs}")
    return jobs[0], next(r for r in reasons if r.startswith("storage fault: "))


def wait_fault_cleared(daemon, series):
    """Waits until the series' job is done with 1 attempt and the fault has cleared."""
    job = daemon.wait_jobs_finished({series}, JOB_TIMEOUT)[series]
    if job["raw"]["attempts"] != 1 or job["raw"]["interruptions"] != 0:
        lib.fail(f"the job finished with attempts {job['raw']['attempts']}, interruptions "
                 f"{job['raw']['interruptions']}; expected 1 and 0")
    lib.wait_until(lambda: readyz(daemon)[0] == 200, 30, "/readyz ready after the fault", log=daemon)
    if daemon.metrics().get("scalestain_storage_fault") != 0:
        lib.fail("scalestain_storage_fault is not 0 after a job succeeded")
    if not daemon.logged("event=storage_fault_cleared"):
        lib.fail("no event=storage_fault_cleared logged")
    return daemon.metrics().get("scalestain_job_fault_retries_total", 0)


def part_d_read_only_folder(args, procs, work):
    import copy
    import glob
    import pwd
    import shutil
    import tempfile
    nobody = pwd.getpwnam("nobody")
    slide = lib.synth(args.cli, os.path.join(work, "d-slide"), 4096, 4096, "--seed", "6", "--tile", "512")
    series = str(lib.read(slide[0], pixels=False).SeriesInstanceUID)
    # The checkout may lie in a folder only root can enter (a mktemp -d clone): nobody's daemon runs from a
    # copy of the binary, with its storage, in a folder of its own that nobody can reach.
    home = tempfile.mkdtemp(prefix="scalestain-nobody-")
    os.chmod(home, 0o711)
    try:
        as_nobody_args = copy.copy(args)
        as_nobody_args.daemon = os.path.join(home, "scalestaind")
        shutil.copy2(args.daemon, as_nobody_args.daemon)
        os.chmod(as_nobody_args.daemon, 0o755)
        storage = os.path.join(home, "d-storage")
        os.mkdir(storage)
        os.chown(storage, nobody.pw_uid, nobody.pw_gid)

        def as_nobody():
            os.setgroups([])
            os.setgid(nobody.pw_gid)
            os.setuid(nobody.pw_uid)
            os.chdir(home)
        daemon = lib.Daemon(as_nobody_args, procs, storage, preexec_fn=as_nobody,
                            settings=["jobs.stable_seconds=1", "jobs.threads_per_job=1", "jobs.max_attempts=1",
                                      "jobs.strip_delay_ms=200", "jobs.fault_retry_initial_seconds=1",
                                      "jobs.fault_retry_max_seconds=2"])
        lib.storescu(daemon.dicom_port, slide)
        staging = os.path.join(storage, "tmp", "job-*")

        def output_folders():
            """The job's staging folder and the folders in it (a folder per pyramid), once there are some."""
            inner = [d for d in glob.glob(os.path.join(staging, "*")) if os.path.isdir(d)]
            return glob.glob(staging) + inner if inner else None
        # Read-only, the staging folder included: a retry can neither clear it nor write in it.
        for folder in lib.wait_until(output_folders, JOB_TIMEOUT, "the job's derived-output folders", log=daemon):
            os.chmod(folder, 0o555)
        job, reason = wait_storage_fault(daemon, series, 2)
        if "Permission denied" not in reason:
            lib.fail(f"the storage fault's reason does not say 'Permission denied': {reason}")
        print(f"(d) during the fault: job {job['state']} with {job['raw']['attempts']} attempt(s); /readyz: {reason}")
        for folder in output_folders():
            os.chmod(folder, 0o755)
        retries = wait_fault_cleared(daemon, series)
        if daemon.stop() != 0:
            lib.fail("scalestaind did not exit 0 after SIGTERM")
        print(f"(d) after the fault: job done with 1 attempt after {retries:.0f} postponed run(s), /readyz ready")
    finally:
        procs.kill_all()  # nobody's daemon, before its folder goes
        shutil.rmtree(home, ignore_errors=True)


def open_idle_association(port, called_ae):
    """An accepted association (Verification) left open and silent: the daemon's DICOM stop waits for it."""
    sock = socket.create_connection(("127.0.0.1", port), timeout=30)
    dicom_ul.send_pdu(sock, dicom_ul.A_ASSOCIATE_RQ, dicom_ul.associate_rq(
        called_ae, "E2EIDLE", {1: ("1.2.840.10008.1.1", ["1.2.840.10008.1.2"])}, 16384))
    pdu_type, _ = dicom_ul.recv_pdu(sock)
    if pdu_type != dicom_ul.A_ASSOCIATE_AC:
        lib.fail(f"the idle association was not accepted (PDU type {pdu_type})")
    return sock


def part_c_drain(args, procs, work):
    slides = [lib.synth(args.cli, os.path.join(work, f"c-slide{i}"), 2048, 2048, "--seed", str(20 + i),
                        "--tile", "256") for i in range(2)]
    series = [str(lib.read(s[0], pixels=False).SeriesInstanceUID) for s in slides]
    storage = lib.fresh_dir(os.path.join(work, "c-storage"))
    daemon = lib.Daemon(args, procs, storage, settings=["jobs.stable_seconds=1", "jobs.threads_per_job=1",
                                                        "jobs.workers=1", "jobs.strip_delay_ms=300"])
    for s in slides:
        lib.storescu(daemon.dicom_port, s)

    def one_running_one_queued():
        jobs = {j["series"]: j for j in daemon.jobs() if j["series"] in series}
        states = sorted(j["state"] for j in jobs.values())
        return jobs if states == ["queued", "running"] else None
    jobs = lib.wait_until(one_running_one_queued, JOB_TIMEOUT, "one job running, the other queued", log=daemon)
    idle = open_idle_association(daemon.dicom_port, daemon.ae_title)
    try:
        code = daemon.stop()
    finally:
        idle.close()
    if code != 0:
        lib.fail(f"scalestaind exited {code} after SIGTERM; log:\n" + daemon.log())
    events = daemon.events()
    after = events[events.index("signal_received"):] if "signal_received" in events else []
    if not after:
        lib.fail("no event=signal_received logged; log:\n" + daemon.log())
    if "job_started" in after or "job_finished" in after:
        lib.fail(f"the draining daemon ran a job after SIGTERM (events after the signal: {after}); log:\n" +
                 daemon.log())
    if "job_checkpointed" not in after:
        lib.fail(f"the running job was not checkpointed (events after the signal: {after})")
    running = next(uid for uid, j in jobs.items() if j["state"] == "running")
    queued = next(uid for uid, j in jobs.items() if j["state"] == "queued")
    with daemon.index() as db:
        rows = {r["series_instance_uid"]: dict(r) for r in db.execute("SELECT * FROM jobs")}
    if rows[running]["state"] != "queued" or rows[running]["error"] != "interrupted: daemon stopping":
        lib.fail(f"the running job ended {rows[running]['state']} ({rows[running]['error']}), not checkpointed")
    if rows[queued]["state"] != "queued" or rows[queued]["attempts"] != 0 or rows[queued]["started_at"] is not None:
        lib.fail(f"the queued job was claimed while draining: {rows[queued]}")
    print(f"(c) after SIGTERM: {after}; both jobs queued, the second never started")


def body(args, procs):
    lib.require_tools("storescu", "echoscu")
    work = lib.fresh_dir(args.work)
    parts = [part_a_two_daemons, part_b_full_disk, part_c_drain, part_d_read_only_folder]
    lib.run_parts(args, parts, work)


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
