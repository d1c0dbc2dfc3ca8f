"""One conflict policy for C-STORE and STOW-RS, checked with tools that share no code with scalestaind: DCMTK's
storescu as people type it (-v to see the status, -R, without which storescu proposes a fixed list of SOP
classes that lacks VL Whole Slide Microscopy, and the called AE title; nothing else) and a STOW-RS POST with urllib, sending a copy
of tests/data/dicom/hd_sm_image.dcm that pydicom changed (an Image Comments attribute added) under the same SOP
Instance UID. Checked:
- the original by storescu is stored (success); the same file again is a success, stored once;
- the modified copy by storescu is refused with 0x0111 (Duplicate SOP Instance) and by STOW-RS with 409 and
  Failure Reason 273 (0x0111); an identical STOW-RS of the original is 200;
- the stored file is still the first (no Image Comments; the index's sha256 is that of the file), and
  conflicts/ holds the modified copies, each logged as event=instance_conflict with its kept_as file;
- concurrent rounds: each round a fresh SOP Instance UID, the original by storescu and a modified copy by
  STOW-RS at once: exactly one of them is accepted, the other refused with 0x0111, and the file in place is
  the winner's, with the index's hash.
"""
import json
import os
import re
import sys
import threading
import urllib.error
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

ROUNDS = 5
MARK = "modified copy under the same SOP Instance UID"


def storescu(daemon, path):
    """storescu as typed by hand; returns its output (stdout and stderr) and exit code."""
    r = lib.run(["storescu", "-v", "-R", "-aec", daemon.ae_title, "127.0.0.1", str(daemon.dicom_port), path], check=False)
    return r.stdout + r.stderr, r.returncode


def stow(daemon, path):
    """STOW-RS POST of one file: (HTTP status, the answer's JSON)."""
    with open(path, "rb") as f:
        body = b"--b\r\nContent-Type: application/dicom\r\n\r\n" + f.read() + b"\r\n--b--\r\n"
    request = urllib.request.Request(f"http://127.0.0.1:{daemon.http_port}/dicom-web/studies", data=body,
                                     method="POST",
                                     headers={"Content-Type": 'multipart/related; type="application/dicom"; boundary=b',
                                              "Accept": "application/dicom+json"})
    try:
        with urllib.request.urlopen(request, timeout=60) as r:
            return r.status, json.loads(r.read() or b"{}")
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read() or b"{}")


def failure_reasons(answer):
    return [item["00081197"]["Value"][0] for item in answer.get("00081198", {}).get("Value", [])]


def modified_copy(source, out):
    import pydicom
    ds = pydicom.dcmread(source)
    ds.ImageComments = MARK
    ds.save_as(out, write_like_original=True)
    return out


def is_modified(path):
    return str(lib.read(path, pixels=False).get("ImageComments", "")) == MARK


def refused_duplicate(result):
    """Whether storescu failed with status 0x0111: DCMTK's table of C-STORE statuses lacks it, so it prints
    "Received Store Response (Unknown Status: 0x111)", and it exits 1, as for any failure."""
    output, code = result
    return code != 0 and re.search(r"Received Store Response \(.*0x0?111\)", output) is not None


def stored_row(daemon, sop):
    db = daemon.index()
    try:
        return db.execute("SELECT path, sha256 FROM instances WHERE sop_instance_uid = ?", (sop,)).fetchone()
    finally:
        db.close()


def check_in_place(daemon, sop, want_modified, what):
    row = stored_row(daemon, sop)
    lib.check(row is not None, f"{what}: no index row for {sop}")
    path = os.path.join(daemon.storage, row["path"])
    lib.check(lib.sha256_file(path) == row["sha256"], f"{what}: the file in place is not the one the index names")
    lib.check(is_modified(path) == want_modified,
              f"{what}: the file in place is the {'original' if is_modified(path) else 'modified copy'}")


def conflicts_of(daemon, sop):
    folder = os.path.join(daemon.storage, "conflicts")
    return [os.path.join(folder, f) for f in sorted(os.listdir(folder)) if f.startswith(sop + ".")]


def body(args, procs):
    lib.require_tools("storescu")
    work = lib.fresh_dir(args.work)
    source = os.path.join(args.data, "dicom", "hd_sm_image.dcm")
    sop = str(lib.read(source, pixels=False).SOPInstanceUID)
    modified = modified_copy(source, os.path.join(work, "modified.dcm"))
    daemon = lib.Daemon(args, procs, os.path.join(work, "storage"), settings=["jobs.stable_seconds=3600"])

    out, code = storescu(daemon, source)
    lib.check(code == 0 and "0x0111" not in out.lower(), f"storescu of the original failed ({code}): {out}")
    out, code = storescu(daemon, source)
    lib.check(code == 0, f"storescu of the same file again failed ({code}): {out}")

    result = storescu(daemon, modified)
    lib.check(refused_duplicate(result), f"storescu of the modified copy was not refused with 0x0111: {result}")
    status, answer = stow(daemon, modified)
    lib.check(status == 409 and failure_reasons(answer) == [0x0111],
              f"STOW-RS of the modified copy answered {status} {json.dumps(answer)[:400]}, expected 409 / 273")
    status, answer = stow(daemon, source)
    lib.check(status == 200, f"STOW-RS of the original again answered {status}: {json.dumps(answer)[:400]}")

    check_in_place(daemon, sop, False, "after the refusals")
    kept = conflicts_of(daemon, sop)
    lib.check(kept and all(is_modified(f) for f in kept), f"conflicts/ holds {kept}, not the modified copies")
    for f in kept:
        lib.wait_until(lambda: daemon.logged("event=instance_conflict", f"sop={sop}", f"kept_as={f}"), 10,
                       f"event=instance_conflict naming {f}", log=daemon)
    lib.wait_until(lambda: daemon.logged("event=instance_refused", f"sop={sop}", "status=0x0111"), 10,
                   "event=instance_refused with status 0x0111", log=daemon)
    refused = daemon.metrics().get('scalestain_instances_refused_total{reason="duplicate_sop_instance"}')
    lib.check(refused == 1, f"the C-STORE refusal is counted {refused} times under reason duplicate_sop_instance")
    print(f"refused by C-STORE and STOW-RS alike; {len(kept)} copies in conflicts/")

    # Both front ends at once, each round under a fresh SOP Instance UID.
    originals = lib.uid_copies(source, os.path.join(work, "rounds"), ROUNDS)
    for i, original in enumerate(originals):
        round_sop = str(lib.read(original, pixels=False).SOPInstanceUID)
        copy = modified_copy(original, os.path.join(work, "rounds", f"modified-{i:03d}.dcm"))
        result = {}
        threads = [threading.Thread(target=lambda: result.update(cstore=storescu(daemon, original))),
                   threading.Thread(target=lambda: result.update(stow=stow(daemon, copy)))]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=lib.TOOL_TIMEOUT)
        cstore_refused = refused_duplicate(result["cstore"])
        lib.check(cstore_refused or result["cstore"][1] == 0, f"round {i}: storescu failed: {result['cstore']}")
        stow_status, stow_answer = result["stow"]
        lib.check(stow_status in (200, 409), f"round {i}: STOW-RS answered {stow_status}")
        stow_refused = stow_status == 409
        lib.check(cstore_refused != stow_refused,
                  f"round {i}: C-STORE {'refused' if cstore_refused else 'accepted'}, STOW-RS {stow_status}: "
                  "exactly one must win")
        if stow_refused:
            lib.check(failure_reasons(stow_answer) == [0x0111], f"round {i}: STOW-RS failure {stow_answer}")
        check_in_place(daemon, round_sop, want_modified=cstore_refused, what=f"round {i}")
        lib.check(len(conflicts_of(daemon, round_sop)) == 1, f"round {i}: not one copy of the loser in conflicts/")
        print(f"round {i}: {'STOW-RS' if cstore_refused else 'C-STORE'} won")

    lib.check(not os.listdir(os.path.join(daemon.storage, "tmp")), "temp files left in tmp/")
    code = daemon.stop()
    lib.check(code == 0, f"scalestaind exited {code} after SIGTERM")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
