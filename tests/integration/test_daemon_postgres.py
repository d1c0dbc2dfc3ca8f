"""scalestaind with its index on PostgreSQL (database.url) does what it does on SQLite.

The test starts Debian's PostgreSQL 15 in a temporary folder (daemon_testlib.PostgresServer) and a DCMTK
storescp as destination "peer", then:
- a daemon with database.url on that server (node.name=node-a) receives a synthetic slide by storescu: every
  file is acknowledged and stored byte-identical (the data set's sha256), the job converts it, C-FIND finds
  the study, the received and the derived series and each derived instance, and every derived instance
  reaches the storescp; the index rows (instances, jobs, outbox) are in PostgreSQL and no index.sqlite is
  written; /metrics has scalestain_node_info{node="node-a",database="postgresql"};
- a restarted daemon on the same database finds the job done and answers C-FIND for the slide;
- with the server stopped, a daemon start ends non-zero with one event=start_failed line naming the
  database.
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

JOB_TIMEOUT = 180
PEER_AE = "PEER"


def find_series(daemon, study, work):
    rows = lib.findscu(daemon.dicom_port, "SERIES", {"StudyInstanceUID": study, "SeriesInstanceUID": "",
                                                     "SeriesDescription": ""}, work)
    return {str(r.SeriesInstanceUID) for r in rows}


def body(args, procs):
    lib.require_tools("storescu", "storescp", "echoscu", "findscu", "runuser")
    work = lib.fresh_dir(args.work)
    pg = lib.PostgresServer()
    try:
        check_on_postgres(args, procs, work, pg)
    finally:
        pg.stop()


def check_on_postgres(args, procs, work, pg):
    url = pg.create_database("scalestain")
    peer_port = lib.free_port()
    peer_dir = lib.fresh_dir(os.path.join(work, "peer"))
    lib.LoggedProcess(procs, ["storescp", "-aet", PEER_AE, "+xa", "-od", peer_dir, str(peer_port)])
    lib.wait_until(lambda: lib.run(["echoscu", "-aec", PEER_AE, "127.0.0.1", str(peer_port)],
                                   check=False).returncode == 0, 30, "storescp PEER")

    slide = lib.synth(args.cli, os.path.join(work, "slide"), 700, 500, "--seed", "5")
    first = lib.read(slide[0], pixels=False)
    study, series = str(first.StudyInstanceUID), str(first.SeriesInstanceUID)
    storage = lib.fresh_dir(os.path.join(work, "storage"))
    settings = [f"database.url={url}", "node.name=node-a", "jobs.stable_seconds=1",
                "outbox.retry_initial_seconds=1", "outbox.retry_max_seconds=2",
                f"destinations.peer.ae_title={PEER_AE}", "destinations.peer.host=127.0.0.1",
                f"destinations.peer.port={peer_port}"]
    daemon = lib.Daemon(args, procs, storage, settings=settings)
    acked = [f for r in lib.storescu(daemon.dicom_port, slide) for f in lib.acknowledged_files(r.stdout + r.stderr)]
    if sorted(acked) != sorted(slide):
        lib.fail(f"storescu had {len(acked)} of {len(slide)} files acknowledged")
    for f in slide:
        ds = lib.read(f, pixels=False)
        stored = os.path.join(storage, "instances", study, series, f"{ds.SOPInstanceUID}.dcm")
        if not os.path.isfile(stored) or lib.dataset_digest(stored) != lib.dataset_digest(f):
            lib.fail(f"acknowledged {f} is not stored intact at {stored}")

    job = daemon.wait_jobs_finished({series}, JOB_TIMEOUT)[series]
    derived_series = set(job["derived"])
    if not derived_series:
        lib.fail(f"the job produced no derived series: {job}")
    found = find_series(daemon, study, work)
    if not ({series} | derived_series) <= found:
        lib.fail(f"C-FIND SERIES of study {study} found {sorted(found)}, expected {series} and {sorted(derived_series)}")
    derived_sops = set()
    for uid in derived_series:
        images = lib.findscu(daemon.dicom_port, "IMAGE", {"StudyInstanceUID": study, "SeriesInstanceUID": uid,
                                                          "SOPInstanceUID": ""}, work)
        derived_sops |= {str(r.SOPInstanceUID) for r in images}
    if not derived_sops:
        lib.fail("C-FIND IMAGE found no derived instance")

    def delivered():
        got = {str(lib.read(p, pixels=False).SOPInstanceUID) for p in lib.dicom_files(peer_dir)}
        return derived_sops <= got
    lib.wait_until(delivered, 90, f"{len(derived_sops)} derived instances at the storescp", log=daemon.log)

    indexed = {row[0] for row in pg.query("scalestain", "SELECT sop_instance_uid FROM instances WHERE origin = 'derived'")}
    if indexed != derived_sops:
        lib.fail(f"PostgreSQL indexes {len(indexed)} derived instances, C-FIND found {len(derived_sops)}")
    lib.wait_until(lambda: pg.query("scalestain", "SELECT count(*) FROM outbox WHERE state <> 'sent'") == [["0"]],
                   30, "every outbox entry sent in PostgreSQL")
    jobs = pg.query("scalestain", f"SELECT state FROM jobs WHERE series_instance_uid = '{series}'")
    if jobs != [["done"]]:
        lib.fail(f"PostgreSQL holds the jobs {jobs} of the series, expected one done")
    if os.path.exists(os.path.join(storage, "index.sqlite")):
        lib.fail("an index.sqlite was written beside database.url")
    _, metrics = daemon.http("/metrics")
    if 'scalestain_node_info{node="node-a",database="postgresql"} 1' not in metrics:
        lib.fail("/metrics lacks scalestain_node_info for node-a on postgresql:\n" + metrics[:2000])
    if not daemon.logged("event=starting", "node=node-a"):
        lib.fail("the start line does not name the node; log:\n" + daemon.log())
    code = daemon.stop()
    if code != 0:
        lib.fail(f"scalestaind exited {code} on SIGTERM")
    print(f"PostgreSQL: {len(slide)} instances stored, {len(derived_series)} derived series, "
          f"{len(derived_sops)} derived instances delivered")

    again = lib.Daemon(args, procs, storage, settings=settings)
    states = {j["id"]: j["state"] for j in again.jobs() if j["series"] == series}
    if list(states.values()) != ["done"]:
        lib.fail(f"after a restart the series' jobs are {states}, expected the one done job")
    if not ({series} | derived_series) <= find_series(again, study, work):
        lib.fail("after a restart C-FIND does not find the slide's series")
    again.stop()

    pg.stop(remove=False)
    down = lib.run(lib.daemon_command(args, storage, lib.free_port(), settings), check=False, timeout=60)
    failed = [line for line in (down.stdout + down.stderr).splitlines() if "event=start_failed" in line]
    if down.returncode == 0 or len(failed) != 1 or "cannot connect" not in failed[0]:
        lib.fail(f"a start with the database down exited {down.returncode}, expected non-zero and one "
                 f"start_failed line naming the database:\n{down.stdout}{down.stderr}")
    print("database down at start:", failed[0][:160])


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
