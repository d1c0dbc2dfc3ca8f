"""A kill -9 campaign against scalestaind: TRIALS times, a daemon on one storage folder receives a fresh
synthetic slide by storescu and is killed with SIGKILL at a random moment after the send starts (uniform in
0..0.5 s every other trial, else in 0.5..MAX_DELAY s: during the C-STORE burst, a conversion, or between). Then one last daemon runs every
job to its end. Reported (and checked: the script exits 1 when one fails):
- acknowledged vs intact: every instance storescu saw acknowledged is indexed, its file holds the data set
  as sent, every index row has its file and every file its row;
- jobs done: the newest job of every series that had an instance acknowledged is done;
- duplicates: derived series of one source with the same description (sensitivity), SOP Instances kept
  apart as conflicts;
- attempts: a kill spends none (each job ends with attempts 1), interruptions counted apart.

Not part of ctest (20 trials take minutes): run it by hand after building, e.g.
  python3 tests/integration/kill_campaign.py --cli build/service/scalestain --data tests/data \\
      --shared ../shared/data/real --work /tmp/kill-campaign
(TRIALS, MAX_DELAY and SEED in the environment change the campaign.)
"""
import collections
import os
import random
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402
from test_daemon_faults import check_acknowledged_intact, check_store_consistent, stored_rows  # noqa: E402

TRIALS = int(os.environ.get("TRIALS", "20"))
MAX_DELAY = float(os.environ.get("MAX_DELAY", "4"))
SIDE = 4096
JOB_TIMEOUT = 600
# A series cut short by a kill may lack middle levels: it waits 5 s for them, not the default 300.
SETTINGS = ["jobs.stable_seconds=1", "jobs.threads_per_job=1", "jobs.incomplete_grace_seconds=5",
            "jobs.strip_delay_ms=20"]


def moment(daemon, sender):
    """What the daemon was doing when struck: 'ingest' (storescu still sending), 'conversion' (a job
    running, of this slide or an earlier one), both joined by '+', or 'idle'."""
    doing = []
    if sender.proc.poll() is None:
        doing.append("ingest")
    if any(j["state"] == "running" for j in daemon.jobs()):
        doing.append("conversion")
    return "+".join(doing) or "idle"


def body(args, procs):
    lib.require_tools("storescu", "echoscu")
    work = lib.fresh_dir(args.work)
    storage = lib.fresh_dir(os.path.join(work, "storage"))
    rng = random.Random(int(os.environ.get("SEED", "10")))
    acked, series_acked, moments = [], set(), collections.Counter()
    for trial in range(TRIALS):
        slide = lib.synth(args.cli, os.path.join(work, f"slide-{trial:02d}"), SIDE, SIDE, "--seed", str(100 + trial))
        daemon = lib.Daemon(args, procs, storage, settings=SETTINGS)
        option = lib.PROPOSE_OPTION.get(str(lib.read(slide[0], pixels=False).file_meta.TransferSyntaxUID))
        cmd = ["storescu", "-v", "-R", *([option] if option else []), "-aet", "E2EKILL", "-aec", daemon.ae_title,
               "127.0.0.1", str(daemon.dicom_port), *slide]
        sender = lib.LoggedProcess(procs, cmd)
        # Every other trial strikes within the C-STORE burst's first moments, the others later.
        delay = rng.uniform(0, 0.5) if trial % 2 == 0 else rng.uniform(0.5, MAX_DELAY)
        time.sleep(delay)
        struck = moment(daemon, sender)
        daemon.kill9()
        sender.proc.wait(timeout=60)
        got = lib.acknowledged_files("\n".join(sender.lines))
        acked += got
        if got:
            series_acked.add(str(lib.read(got[0], pixels=False).SeriesInstanceUID))
        moments[struck] += 1
        if not got and struck == "idle":
            lib.fail("storescu had ended before the kill without an acknowledged instance:\n" + sender.log())
        print(f"trial {trial + 1:2d}: killed after {delay:.2f} s during {struck}, {len(got)}/{len(slide)} "
              "acknowledged", flush=True)

    daemon = lib.Daemon(args, procs, storage, settings=SETTINGS[:3])
    rows = stored_rows(daemon)
    check_acknowledged_intact(storage, rows, acked, "after the campaign")
    print(f"acknowledged {len(acked)}, intact {len(acked)}")

    jobs = daemon.wait_jobs_finished(series_acked, JOB_TIMEOUT, states=("done", "failed", "skipped"))
    # Only once the workers are idle: a derived file is renamed into place just before its index row.
    rows = stored_rows(daemon)
    check_store_consistent(storage, rows)
    done = [j for j in jobs.values() if j["state"] == "done"]
    attempts = collections.Counter(j["raw"]["attempts"] for j in jobs.values())
    interruptions = sum(j["raw"]["interruptions"] for j in jobs.values())
    with daemon.index() as db:
        descriptions = list(db.execute(
            "SELECT derived_from_series, series_description, count(*) FROM series WHERE origin = 'derived'"
            " AND modality != 'KO' GROUP BY derived_from_series, series_description HAVING count(*) > 1"))
        conflicts = db.execute("SELECT count(*) FROM conflicts").fetchone()[0]
    print(f"{len(rows)} instances indexed, every one with its file and every file with its row")
    print(f"kills: {dict(moments)}; jobs done {len(done)}/{len(series_acked)}; attempts {dict(attempts)}; "
          f"interruptions {interruptions}; duplicate derived series {len(descriptions)}; conflicts {conflicts}")
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")
    if len(done) != len(series_acked):
        lib.fail(f"jobs not done: {[(j['series'], j['state'], j['error']) for j in jobs.values() if j['state'] != 'done']}")
    if set(attempts) != {1}:
        lib.fail(f"attempts {dict(attempts)}: a kill spent an attempt")
    if descriptions or conflicts:
        lib.fail(f"duplicates: {descriptions}, {conflicts} conflicts")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
