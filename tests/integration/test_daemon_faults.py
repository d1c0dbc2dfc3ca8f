"""scalestaind under faults: each part starts its own daemon(s) on free ports and a fresh storage folder.

(a) kill -9 during a C-STORE burst: 30 instances (copies of a real 2.3 MB slide under new SOP UIDs) go out
    in one storescu association; the daemon is killed after a few are acknowledged. After a restart every
    instance storescu saw acknowledged is indexed, its file exists with the indexed sha256 and holds the
    data set exactly as sent; every index row has its file, every stored file its row, no temp file is left;
    sending the whole burst again then succeeds and stores each instance once.
(b) kill -9 during a job: a synthetic 8192x8192 slide is converted once without a crash (reference) and once
    killed twice while GET /api/v1/jobs says its job is running (the index still says running after each
    kill). A kill is not the job's failure: after each restart the job reports 0 attempts spent and one more
    interruption; after the last restart the same job reruns to done with 1 attempt and 2 interruptions
    (before, it reached attempts 3 of 3, one kill from failing), and its derived series are the
    reference's: the same Series and SOP Instance UIDs, the same pixel data bytes.
(c) destination down, then up: derived instances fail to reach a destination nothing listens on
    (scalestain_send_failures_total > 0, scalestain_outbox_depth > 0), the daemon is restarted (the outbox
    is persistent), then a storescp starts on that port: every derived instance arrives, unchanged, and the
    outbox drains to 0.
(d) full disk: an 8 MiB tmpfs as storage; a small instance is stored, then copies of a 2.3 MB one until the
    store refuses: storescu sees status 0xA700 (out of resources), the refusal is counted in /metrics, and
    what was acknowledged before is intact. Run twice: with storage.min_free_bytes = 3 MiB (refused before
    receiving) and with 0 (the file system fills up while an instance is received). Skipped (with a
    message) where mount is not permitted.
"""
import os
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

BURST = 30
KILL_AFTER_ACKS = 4
JOB_SIDE = 8192
JOB_TIMEOUT = 240
NO_JOBS = "jobs.stable_seconds=3600"  # parts that only store keep the series from becoming jobs


def stored_rows(daemon):
    with daemon.index() as db:
        return {r["sop_instance_uid"]: dict(r) for r in db.execute("SELECT * FROM instances")}


def check_store_consistent(storage, rows):
    """Every row's file exists with its size and sha256; every file under instances/ has a row; tmp/ is empty."""
    for sop, r in rows.items():
        path = os.path.join(storage, r["path"])
        if not os.path.isfile(path):
            lib.fail(f"indexed instance {sop} has no file {r['path']}")
        if os.path.getsize(path) != r["size_bytes"] or lib.sha256_file(path) != r["sha256"]:
            lib.fail(f"stored file {r['path']} does not match its index row (size or sha256)")
    indexed = {os.path.normpath(r["path"]) for r in rows.values()}
    on_disk = {os.path.relpath(p, storage) for p in lib.dicom_files(os.path.join(storage, "instances"))}
    if on_disk - indexed:
        lib.fail(f"files in the store without an index row: {sorted(on_disk - indexed)[:5]}")
    leftovers = lib.dicom_files(os.path.join(storage, "tmp"))
    if leftovers:
        lib.fail(f"temp files left after recovery: {leftovers[:5]}")


def check_acknowledged_intact(storage, rows, acked, what):
    for f in acked:
        sop = str(lib.read(f, pixels=False).SOPInstanceUID)
        if sop not in rows:
            lib.fail(f"{what}: {os.path.basename(f)} ({sop}) was acknowledged but is not in the index")
        stored = os.path.join(storage, rows[sop]["path"])
        if lib.dataset_digest(stored) != lib.dataset_digest(f):
            lib.fail(f"{what}: stored {rows[sop]['path']} differs from the acknowledged {os.path.basename(f)}")


def part_a_store_burst(args, procs, work):
    storage = lib.fresh_dir(os.path.join(work, "a-storage"))
    from pydicom.uid import generate_uid
    files = lib.uid_copies(os.path.join(args.data, "dicom", "w2d_raw.dicom"), os.path.join(work, "a-burst"), BURST,
                           series_uid=generate_uid(prefix="1.2.826.0.1.3680043.8.498."))
    daemon = lib.Daemon(args, procs, storage, settings=[NO_JOBS])
    acks = threading.Semaphore(0)
    cmd = ["storescu", "-v", "-R", "-aet", "E2EBURST", "-aec", daemon.ae_title, "127.0.0.1", str(daemon.dicom_port), *files]
    sender = lib.LoggedProcess(procs, cmd, on_line=lambda l: l and "Received Store Response" in l and acks.release())
    for i in range(KILL_AFTER_ACKS):
        if not acks.acquire(timeout=60):
            lib.fail(f"storescu got {i} store responses in 60 s; its output:\n{sender.log()}\ndaemon:\n{daemon.log()}")
    daemon.kill9()
    sender.proc.wait(timeout=60)
    acked = lib.acknowledged_files("\n".join(sender.lines))
    if len(acked) < KILL_AFTER_ACKS or len(acked) >= BURST:
        lib.fail(f"{len(acked)} of {BURST} instances acknowledged: the kill did not land mid-burst")

    daemon = lib.Daemon(args, procs, storage, settings=[NO_JOBS])
    rows = stored_rows(daemon)
    check_store_consistent(storage, rows)
    check_acknowledged_intact(storage, rows, acked, "after kill -9")
    print(f"(a) killed after {len(acked)}/{BURST} acknowledged; after restart {len(rows)} indexed, all intact")

    lib.storescu(daemon.dicom_port, files, calling_ae="E2EBURST")
    rows = stored_rows(daemon)
    if len(rows) != BURST:
        lib.fail(f"after re-sending the burst the index holds {len(rows)} instances, expected {BURST}")
    check_store_consistent(storage, rows)
    check_acknowledged_intact(storage, rows, files, "after re-sending")
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")


def derived_output(daemon):
    """{sop uid: (series uid, sha256 of Pixel Data)} of every derived instance in the daemon's store."""
    import hashlib
    with daemon.index() as db:
        rows = list(db.execute("SELECT sop_instance_uid, series_instance_uid, path FROM instances WHERE origin = 'derived'"))
    out = {}
    for r in rows:
        ds = lib.read(os.path.join(daemon.storage, r["path"]))
        out[r["sop_instance_uid"]] = (r["series_instance_uid"], hashlib.sha256(ds.PixelData).hexdigest())
    return out


def part_b_job_crash(args, procs, work):
    slide = lib.synth(args.cli, os.path.join(work, "b-slide"), JOB_SIDE, JOB_SIDE, "--seed", "11", "--tile", "512")
    series = str(lib.read(slide[0], pixels=False).SeriesInstanceUID)
    settings = ["jobs.stable_seconds=1", "jobs.threads_per_job=1"]

    reference = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "b-reference")), settings=settings)
    lib.storescu(reference.dicom_port, slide)
    raw = reference.wait_jobs_finished({series}, JOB_TIMEOUT)[series]["raw"]
    print(f"(b) reference conversion took {(raw['finished_at_ms'] - raw['started_at_ms']) / 1000:.1f} s")
    expected = derived_output(reference)
    reference.stop()
    if not expected:
        lib.fail("the reference run stored no derived instance")

    storage = lib.fresh_dir(os.path.join(work, "b-crash"))
    kills = 2
    for kill in range(1, kills + 1):
        # A pause after every strip keeps the job running long after the poll below sees it start.
        daemon = lib.Daemon(args, procs, storage, settings=settings + ["jobs.strip_delay_ms=300"])
        if kill == 1:
            lib.storescu(daemon.dicom_port, slide)
        else:
            # The recovered job shows what the kills cost it: no attempt but the run under way, if a worker
            # has claimed it again already.
            recovered = lib.read_job_row(daemon, series)
            cost = (1 if recovered["state"] == "running" else 0, kill - 1)
            if (recovered["attempts"], recovered["interruptions"]) != cost:
                lib.fail(f"after kill {kill - 1} the {recovered['state']} job has attempts {recovered['attempts']}, "
                         f"interruptions {recovered['interruptions']}: expected {cost} (a kill spends no attempt)")

        def running_job():
            states = {j["state"] for j in daemon.jobs() if j["series"] == series}
            if states & {"done", "failed", "skipped"}:
                lib.fail(f"the job ended ({states}) before it was seen running, despite jobs.strip_delay_ms")
            return "running" in states

        lib.wait_until(running_job, JOB_TIMEOUT, "the job to run", interval=0.05)
        time.sleep(0.2)  # into the conversion, so part of its output may already be written
        daemon.kill9()
        with daemon.index() as db:
            states = [r[0] for r in db.execute("SELECT state FROM jobs WHERE series_instance_uid = ?", (series,))]
        if states != ["running"]:
            lib.fail(f"at kill {kill} the index holds jobs {states} for the series, expected one running: the kill "
                     "missed the conversion")

    daemon = lib.Daemon(args, procs, storage, settings=settings)
    job = daemon.wait_jobs_finished({series}, JOB_TIMEOUT)[series]
    if (job["raw"].get("attempts"), job["raw"].get("interruptions")) != (1, kills):
        lib.fail(f"the job after {kills} kills reports attempts {job['raw'].get('attempts')}, interruptions "
                 f"{job['raw'].get('interruptions')}: expected 1 and {kills}")
    got = derived_output(daemon)
    if set(got) != set(expected):
        lib.fail(f"after the crash the derived instances differ: {len(set(got) - set(expected))} extra, "
                 f"{len(set(expected) - set(got))} missing of {len(expected)}")
    changed = [sop for sop in expected if got[sop] != expected[sop]]
    if changed:
        lib.fail(f"{len(changed)} derived instance(s) differ from the reference (series or pixels), e.g. {changed[0]}")
    if sorted(job["derived"]) != sorted({s for s, _ in expected.values()}):
        lib.fail(f"the job lists derived series {job['derived']}, the store holds {sorted({s for s, _ in expected.values()})}")
    print(f"(b) killed {kills} times during the job; after restart job {job['id']} is done with 1 attempt and "
          f"{kills} interruptions, {len(got)} derived instances identical to the reference")
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")


def part_c_destination_down(args, procs, work):
    slide = lib.synth(args.cli, os.path.join(work, "c-slide"), 700, 500, "--seed", "5")
    series = str(lib.read(slide[0], pixels=False).SeriesInstanceUID)
    storage = lib.fresh_dir(os.path.join(work, "c-storage"))
    dest_port = lib.free_port()
    settings = ["jobs.stable_seconds=1", "destinations.down.ae_title=E2EDEST", "destinations.down.host=127.0.0.1",
                f"destinations.down.port={dest_port}", "outbox.retry_initial_seconds=1", "outbox.retry_max_seconds=2"]
    daemon = lib.Daemon(args, procs, storage, settings=settings)
    lib.storescu(daemon.dicom_port, slide)
    daemon.wait_jobs_finished({series}, JOB_TIMEOUT)

    def failing():
        m = daemon.metrics()
        return m.get("scalestain_send_failures_total", 0) > 0 and m.get("scalestain_outbox_depth", 0) > 0 and m
    m = lib.wait_until(failing, 60, "send failures and a non-empty outbox in /metrics", log=daemon)
    print(f"(c) destination down: {m['scalestain_send_failures_total']:.0f} send failures, outbox depth "
          f"{m['scalestain_outbox_depth']:.0f}")
    daemon.kill9()  # the outbox lives in the index: a crash loses none of it

    daemon = lib.Daemon(args, procs, storage, settings=settings)
    with daemon.index() as db:
        derived = {r["sop_instance_uid"]: r["path"] for r in
                   db.execute("SELECT sop_instance_uid, path FROM instances WHERE origin = 'derived'")}
    if not derived:
        lib.fail("no derived instance stored")
    rx_dir = lib.fresh_dir(os.path.join(work, "c-received"))
    lib.LoggedProcess(procs, ["storescp", "-aet", "E2EDEST", "+xa", "-od", rx_dir, str(dest_port)])

    def drained():
        received = {str(lib.read(p, pixels=False).SOPInstanceUID): p for p in lib.dicom_files(rx_dir)}
        return set(derived) <= set(received) and daemon.metrics().get("scalestain_outbox_depth", 1) == 0 and received
    received = lib.wait_until(drained, 60, f"{len(derived)} derived instances at the destination and an empty outbox",
                              interval=0.5, log=daemon)
    for sop, rel in derived.items():
        if lib.dataset_digest(received[sop]) != lib.dataset_digest(os.path.join(storage, rel)):
            lib.fail(f"derived instance {sop} arrived changed at the destination")
    print(f"(c) destination up: all {len(derived)} derived instances arrived, outbox empty")
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")


def fill_store(args, procs, work, storage, min_free_bytes):
    """Stores a small instance, then copies of a 2.3 MB one until the store refuses; checks the refusal and
    that everything acknowledged is intact."""
    label = f"(d) min_free_bytes={min_free_bytes}"
    daemon = lib.Daemon(args, procs, storage, settings=[NO_JOBS, f"storage.min_free_bytes={min_free_bytes}"])
    try:
        small = os.path.join(args.data, "dicom", "hd_sm_image.dcm")
        lib.storescu(daemon.dicom_port, [small])
        copies = lib.uid_copies(os.path.join(args.data, "dicom", "w2d_raw.dicom"), os.path.join(work, "d-copies"), 5)
        out = "\n".join(r.stdout + r.stderr for r in lib.storescu(daemon.dicom_port, copies, check=False))
        acked = lib.acknowledged_files(out)
        if "OutOfResources" not in out.replace(" ", "") and "a700" not in out.lower():
            lib.fail(f"{label}: storescu filling an 8 MiB store saw no 0xA700 (out of resources):\n"
                     f"{out[-600:]}\ndaemon log:\n{daemon.log(3)}")
        rows = stored_rows(daemon)
        check_acknowledged_intact(storage, rows, [small] + acked, label)
        check_store_consistent(storage, rows)
        refused = lib.metric_sum(daemon.metrics(), "scalestain_instances_refused_total")
        if refused < 1:
            lib.fail(f"{label}: the refused instance is not counted in scalestain_instances_refused_total")
        print(f"{label}: {len(acked)} of {len(copies)} copies stored before 0xA700, earlier instances intact")
        if daemon.stop() != 0:
            lib.fail(f"{label}: scalestaind did not exit 0 after SIGTERM")
    finally:
        if daemon.alive():
            daemon.kill9()


def mounts_under(folder):
    folder = os.path.realpath(folder)
    with open("/proc/mounts") as f:
        points = [line.split()[1] for line in f]
    return [p for p in points if p == folder or p.startswith(folder + "/")]


def unmount(mount_point):
    """umount, retried while a just-killed process may still hold the file system, then lazily."""
    for _ in range(10):
        if not mounts_under(mount_point) or lib.run(["umount", mount_point], check=False).returncode == 0:
            return
        time.sleep(0.5)
    lib.run(["umount", "-l", mount_point], check=False)


def part_d_full_disk(args, procs, work):
    """Twice on a fresh 8 MiB tmpfs: refused by the free-space limit (3 MiB kept free), and by the file
    system itself filling up mid-instance (no limit)."""
    failures = []
    for min_free in (3 << 20, 0):
        mount_point = lib.fresh_dir(os.path.join(work, "d-tmpfs"))
        r = lib.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", mount_point], check=False)
        if r.returncode != 0:
            print(f"SKIP (d): cannot mount a tmpfs ({(r.stderr or r.stdout).strip()}); run as root to test a full disk")
            return
        try:
            storage = os.path.join(mount_point, "storage")
            os.makedirs(storage)
            fill_store(args, procs, work, storage, min_free)
        except lib.TestFailed as e:
            print(f"FAIL: {e}")
            failures.append(str(e).split(":")[0])
        finally:
            unmount(mount_point)
    if failures:
        lib.fail(", ".join(failures) + " failed")


def body(args, procs):
    lib.require_tools("storescu", "storescp", "echoscu")
    for point in sorted(mounts_under(args.work), reverse=True):  # left by an interrupted run
        unmount(point)
    work = lib.fresh_dir(args.work)
    parts = [part_a_store_burst, part_b_job_crash, part_c_destination_down, part_d_full_disk]
    lib.run_parts(args, parts, work)


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
