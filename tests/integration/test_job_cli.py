"""`scalestain job` against a running scalestaind, as an operator types it: a job that failed for good (one
of its stored instances unreadable while it ran, max_attempts=1) is listed by `job list --state failed` and,
once the file is whole again, requeued by `job retry ID` with an ops token read from a file; the job then
finishes done, and its derived series are stored. The refusals exit with the documented codes: no token 64
(401), a viewer's token 64 (403), a job that has not failed 65 (409), an unknown job 66 (404), no daemon
listening 75."""
import glob
import json
import os
import shutil
import subprocess
import sys

sys.dont_write_bytecode = True
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

JOB_TIMEOUT = 120


def add_token(cli, path, name, role):
    out = lib.run([cli, "token", "add", "--file", path, "--name", name, "--role", role])
    return out.stdout.strip()


def job_cli(args, daemon_url, *words, token_file=None, env_token=None):
    cmd = [args.cli, "job", *words, "--url", daemon_url]
    if token_file:
        cmd += ["--token-file", token_file]
    env = {k: v for k, v in os.environ.items() if k != "SCALESTAIN_TOKEN"}
    if env_token:
        env["SCALESTAIN_TOKEN"] = env_token
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env)


def expect_exit(result, code, what):
    if result.returncode != code:
        lib.fail(f"{what}: exit {result.returncode}, expected {code}; stdout {result.stdout!r} "
                 f"stderr {result.stderr!r}")


def body(args, procs):
    lib.require_tools("storescu")
    work = lib.fresh_dir(args.work)
    files = lib.synth(args.cli, os.path.join(work, "synth"), 700, 500, "--tile", "256", "--seed", "11")
    series = str(lib.read(files[0], pixels=False).SeriesInstanceUID)

    tokens_file = os.path.join(work, "tokens")
    ops = add_token(args.cli, tokens_file, "night-operator", "ops")
    viewer = add_token(args.cli, tokens_file, "alice", "viewer")
    ops_file = os.path.join(work, "ops.token")
    with open(ops_file, "w") as f:
        f.write(ops + "\n")
    os.chmod(ops_file, 0o600)

    storage = lib.fresh_dir(os.path.join(work, "storage"))
    daemon = lib.Daemon(args, procs, storage, settings=[
        "jobs.stable_seconds=2", "jobs.max_attempts=1", f"http.tokens_file={tokens_file}"])
    url = f"http://127.0.0.1:{daemon.http_port}"
    lib.storescu(daemon.dicom_port, files)

    # One stored instance made unreadable before the series is stable: the job's only attempt fails.
    stored = sorted(glob.glob(os.path.join(storage, "instances", "*", series, "*.dcm")),
                    key=os.path.getsize, reverse=True)
    lib.check(len(stored) == len(files), f"the store holds {len(stored)} instances of the series, sent {len(files)}")
    keep = os.path.join(work, "whole.dcm")
    shutil.copyfile(stored[0], keep)
    with open(stored[0], "r+b") as f:
        f.truncate(os.path.getsize(keep) // 2)

    def failed_job():
        jobs = [j for j in daemon_jobs(daemon, ops) if j["series"] == series]
        if any(j["state"] == "done" for j in jobs):
            lib.fail("the job finished done although an instance was truncated")
        return next((j for j in jobs if j["state"] == "failed"), None)

    job = lib.wait_until(failed_job, JOB_TIMEOUT, "the job to fail")
    job_id = str(job["id"])

    # Refusals: no credential, the wrong role, a job that does not exist, a daemon not there.
    expect_exit(job_cli(args, url, "retry", job_id), 64, "retry without a token")
    expect_exit(job_cli(args, url, "retry", job_id, env_token=viewer), 64, "retry with a viewer token")
    missing = job_cli(args, url, "retry", "999999", token_file=ops_file)
    expect_exit(missing, 66, "retry of an unknown job")
    lib.check("404" in missing.stderr, f"the unknown job's refusal does not say 404: {missing.stderr!r}")
    expect_exit(job_cli(args, f"http://127.0.0.1:{lib.free_port()}", "list", token_file=ops_file), 75,
                "list with no daemon listening")

    listed = job_cli(args, url, "list", "--state", "failed", token_file=ops_file)
    expect_exit(listed, 0, "job list --state failed")
    ids = [j["id"] for j in json.loads(listed.stdout)["jobs"]]
    lib.check(ids == [job["id"]], f"job list --state failed lists {ids}, expected [{job['id']}]")

    # The fault mended, the operator requeues the job; it runs again and ends done.
    shutil.copyfile(keep, stored[0])
    retried = job_cli(args, url, "retry", job_id, env_token=ops)
    expect_exit(retried, 0, "retry of the failed job")
    lib.check(json.loads(retried.stdout)["id"] == job["id"], f"retry answered {retried.stdout!r}")

    def finished_again():
        newest = max((j for j in daemon_jobs(daemon, ops) if j["series"] == series), key=lambda j: j["id"])
        return newest if newest["state"] in ("done", "failed", "skipped") else None

    done = lib.wait_until(finished_again, JOB_TIMEOUT, "the retried job to finish")
    lib.check(done["id"] == job["id"], f"the series' newest job is {done['id']}, expected the retried {job_id}")
    lib.check(done["state"] == "done", f"the retried job ended {done['state']} ({done['error']})")
    lib.check(done["derived"], "the retried job lists no derived series")

    # A job that has not failed is refused: 409, exit 65.
    again = job_cli(args, url, "retry", job_id, token_file=ops_file)
    expect_exit(again, 65, "retry of a done job")
    lib.check("409" in again.stderr, f"the done job's refusal does not say 409: {again.stderr!r}")
    daemon.stop()


def daemon_jobs(daemon, token):
    import urllib.request
    req = urllib.request.Request(f"http://127.0.0.1:{daemon.http_port}/api/v1/jobs",
                                 headers={"Authorization": f"Bearer {token}"})
    with urllib.request.urlopen(req, timeout=10) as r:
        return [lib.normalise_job(j) for j in json.load(r)["jobs"]]


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
