"""A PACS administrator retrieves a whole slide with DCMTK's findscu, getscu and movescu on their defaults.

One daemon on free ports receives a synthetic JPEG slide (`scalestain synth`) and converts it; its store then
holds the JPEG source series and the derived series (JPEG 2000). The commands of docs/operator.md's section
"Querying and retrieving with DCMTK" are then run exactly as shown there (by bash, with PATIENT and STUDY
set, `localhost 11112` replaced by the daemon's address), in a fresh folder:
- findscu -P at the PATIENT level finds the slide's patient (Patient Root, PS3.4 C.6.1), at the STUDY level
  (Patient ID the key above) its study, at the SERIES level every series of the slide;
- getscu (Patient Root, uncompressed storage contexts only) of the study and of the patient, and movescu
  (Patient Root) of the study to a storescp on its defaults (uncompressed only) known to the daemon as
  destinations.pacs: every instance of every series arrives, in Explicit VR Little Endian, its pixels equal
  to the stored instance decoded independently: by pydicom's handlers, the JPEG frames by Pillow (libjpeg
  with its YCbCr to RGB conversion; pydicom leaves YBR_FULL_422 unconverted); lossy instances still say
  Lossy Image Compression 01 with their method; each tool exits 0 and no association release fails;
- each retrieve leaves an audit line with outcome=success and the instance count.
Not from the document: a patient name wildcard finds the patient; getscu +xr (its one storage context led by
RLE, which the daemon accepts but cannot encode) gets every sub-operation failed (0xA702) with an Error
Comment naming the SOP class and the stored syntax, its release still succeeds, the daemon logs one
event=retrieve_instance_failed line per instance and audits outcome=failure with the counts; Study Root
still refuses the PATIENT level.
"""
import io
import os
import re
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402

OPERATOR_DOC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "operator.md")
SECTION = "## Querying and retrieving with DCMTK"
JOB_TIMEOUT = 180
PACS_AE = "PACS"
EXPLICIT = "1.2.840.10008.1.2.1"
JPEG_BASELINE = "1.2.840.10008.1.2.4.50"
NATIVE = ("1.2.840.10008.1.2", EXPLICIT)


def documented_commands():
    """The lines of the first sh block after SECTION in docs/operator.md."""
    lines = open(OPERATOR_DOC, encoding="utf-8").read().splitlines()
    start = next((i for i, line in enumerate(lines) if line.strip() == SECTION), None)
    if start is None:
        lib.fail(f"docs/operator.md has no section {SECTION!r}")
    block = next((i for i in range(start, len(lines)) if lines[i].strip() == "```sh"), None)
    if block is None:
        lib.fail(f"the section {SECTION!r} of docs/operator.md shows no ```sh block")
    commands = []
    for line in lines[block + 1:]:
        if line.strip() == "```":
            return commands
        if line.strip():
            commands.append(line.strip())
    lib.fail("the ```sh block of docs/operator.md is not closed")


def run_shell(command, cwd, env):
    r = subprocess.run(["bash", "-c", command], cwd=cwd, env=env, capture_output=True, text=True,
                       timeout=lib.TOOL_TIMEOUT)
    return r.returncode, r.stdout + r.stderr


def responses(findscu_output):
    """The identifiers findscu printed: [{(group, element): value}]."""
    out = []
    for block in findscu_output.split("Find Response:")[1:]:
        found = {}
        for m in re.finditer(r"\(([0-9a-f]{4}),([0-9a-f]{4})\) \w\w \[([^\]]*)\]", block):
            found[(int(m.group(1), 16), int(m.group(2), 16))] = m.group(3).strip(" \0")
        out.append(found)
    return out


PATIENT_ID, PATIENT_NAME, STUDY_UID, SERIES_UID = (0x0010, 0x0020), (0x0010, 0x0010), (0x0020, 0x000D), (0x0020, 0x000E)


def reference_pixels(path):
    """The stored instance decoded independently of the daemon."""
    import numpy as np
    from PIL import Image
    from pydicom.encaps import generate_pixel_data_frame
    ds = lib.read(path)
    syntax = str(ds.file_meta.TransferSyntaxUID)
    if syntax == JPEG_BASELINE and int(ds.SamplesPerPixel) == 3:
        frames = [np.array(Image.open(io.BytesIO(f)).convert("RGB"))
                  for f in generate_pixel_data_frame(ds.PixelData, int(ds.get("NumberOfFrames", 1)))]
        return np.stack(frames) if len(frames) > 1 else frames[0]
    return ds.pixel_array


def check_received(folder, stored, what):
    """Every stored instance arrived in folder, uncompressed, with the stored pixels and lossy history."""
    import numpy as np
    got = {}
    for p in lib.dicom_files(folder):
        ds = lib.read(p)
        got[str(ds.SOPInstanceUID)] = ds
    missing = set(stored) - set(got)
    if missing:
        series = sorted({stored[s]["series"] for s in missing})
        lib.fail(f"{what}: {len(missing)} of {len(stored)} instances did not arrive (series {series})")
    for sop, row in stored.items():
        ds = got[sop]
        if str(ds.file_meta.TransferSyntaxUID) not in NATIVE:
            lib.fail(f"{what}: {sop} arrived in {ds.file_meta.TransferSyntaxUID}, not uncompressed")
        want = reference_pixels(row["path"])
        have = ds.pixel_array
        if have.shape != want.shape or not np.array_equal(have, want):
            diff = int(np.abs(have.astype(int) - want.astype(int)).max()) if have.shape == want.shape else None
            lib.fail(f"{what}: the pixels of {sop} (stored in {row['syntax']}) differ from the stored instance's "
                     f"(shapes {have.shape} {want.shape}, largest difference {diff})")
        source = lib.read(row["path"], pixels=False)
        if row["syntax"] == JPEG_BASELINE or str(source.get("LossyImageCompression", "")) == "01":
            if str(ds.get("LossyImageCompression", "")) != "01" or "ISO_10918_1" not in str(
                    ds.get("LossyImageCompressionMethod", "")):
                lib.fail(f"{what}: lossy {sop} arrived with Lossy Image Compression "
                         f"{ds.get('LossyImageCompression')!r}, method {ds.get('LossyImageCompressionMethod')!r}")
    print(f"{what}: {len(stored)} instances of {len({r['series'] for r in stored.values()})} series, pixels equal")


def audit_lines(daemon, how):
    return [line for line in list(daemon.lines) if "event=audit" in line and f"how={how}" in line]


def body(args, procs):
    lib.require_tools("storescu", "findscu", "getscu", "movescu", "storescp", "echoscu")
    work = lib.fresh_dir(args.work)
    synthetic = lib.synth(args.cli, os.path.join(work, "synth"), 1300, 900, "--tile", "256", "--seed", "3")
    pacs_port = lib.free_port()
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")), settings=[
        "jobs.stable_seconds=2",
        f"destinations.pacs.ae_title={PACS_AE}", "destinations.pacs.host=127.0.0.1",
        f"destinations.pacs.port={pacs_port}",
        "outbox.retry_initial_seconds=3600", "outbox.retry_max_seconds=3600"])
    lib.storescu(daemon.dicom_port, synthetic, calling_ae="E2ESYNTH")
    first = lib.read(synthetic[0], pixels=False)
    source_series, study, patient = str(first.SeriesInstanceUID), str(first.StudyInstanceUID), str(first.PatientID)
    jobs = daemon.wait_jobs_finished({source_series}, JOB_TIMEOUT)
    derived = jobs[source_series]["derived"]
    if not derived:
        lib.fail(f"the job of {source_series} made no derived series")
    with daemon.index() as db:
        rows = db.execute("SELECT i.sop_instance_uid, i.series_instance_uid, i.transfer_syntax_uid, i.path "
                          "FROM instances i JOIN series s ON s.series_instance_uid = i.series_instance_uid "
                          "WHERE s.study_instance_uid = ?", (study,)).fetchall()
    stored = {sop: {"series": series, "syntax": syntax,
                    "path": path if os.path.isabs(path) else os.path.join(daemon.storage, path)}
              for sop, series, syntax, path in rows}
    series_all = {r["series"] for r in stored.values()}
    if series_all != {source_series, *derived}:
        lib.fail(f"the study holds series {sorted(series_all)}, expected the source and {derived}")
    syntaxes = sorted({r["syntax"] for r in stored.values()})
    print(f"stored: {len(stored)} instances in {len(series_all)} series, syntaxes {syntaxes}")

    # The destination the documented movescu names: a storescp on its defaults.
    moved = lib.fresh_dir(os.path.join(work, "pacs"))
    lib.LoggedProcess(procs, ["storescp", "-aet", PACS_AE, "-od", moved, str(pacs_port)])
    lib.wait_until(lambda: lib.run(["echoscu", "-aec", PACS_AE, "127.0.0.1", str(pacs_port)],
                                   check=False).returncode == 0, 20, "storescp to listen")

    # The documented commands, as shown.
    shell = lib.fresh_dir(os.path.join(work, "shell"))
    env = dict(os.environ, PATIENT=patient, STUDY=study)
    address = f"127.0.0.1 {daemon.dicom_port}"
    ran = {}
    for command in documented_commands():
        if "localhost 11112" not in command and not command.startswith("mkdir"):
            lib.fail(f"docs/operator.md shows {command!r}, which names no `localhost 11112`")
        code, output = run_shell(command.replace("localhost 11112", address), shell, env)
        print(f"$ {command}\n  exit {code}")
        if code != 0:
            lib.fail(f"`{command}` exited {code}:\n{output[-3000:]}")
        if "Release Failed" in output or "P-Data PDU arrived" in output:
            lib.fail(f"`{command}`: the association release failed:\n{output[-3000:]}")
        tool = command.split()[0]
        level = re.search(r"QueryRetrieveLevel=(\w+)", command)
        ran[(tool, level.group(1) if level else "")] = (command, output)

    for needed in [("findscu", "PATIENT"), ("findscu", "STUDY"), ("findscu", "SERIES"), ("getscu", "STUDY"),
                   ("getscu", "PATIENT"), ("movescu", "STUDY")]:
        if needed not in ran:
            lib.fail(f"docs/operator.md shows no {needed[0]} at the {needed[1]} level")

    patients = responses(ran[("findscu", "PATIENT")][1])
    if not any(r.get(PATIENT_ID) == patient and r.get(PATIENT_NAME) == str(first.PatientName) for r in patients):
        lib.fail(f"findscu -P at the PATIENT level found {patients}, not {patient} {first.PatientName}")
    studies = [r.get(STUDY_UID) for r in responses(ran[("findscu", "STUDY")][1])]
    if studies != [study]:
        lib.fail(f"findscu -P at the STUDY level for {patient} found {studies}, not [{study}]")
    found_series = {r.get(SERIES_UID) for r in responses(ran[("findscu", "SERIES")][1])}
    if found_series != series_all:
        lib.fail(f"findscu -P at the SERIES level found {sorted(found_series)}, expected {sorted(series_all)}")

    for tool, level in [("getscu", "STUDY"), ("getscu", "PATIENT")]:
        command = ran[(tool, level)][0]
        folder = re.search(r"-od (\S+)", command)
        if not folder:
            lib.fail(f"the documented `{command}` names no -od folder")
        check_received(os.path.join(shell, folder.group(1)), stored, f"getscu at the {level} level")
    lib.wait_until(lambda: len(lib.dicom_files(moved)) >= len(stored), 30, "storescp to write what was moved")
    check_received(moved, stored, "movescu at the STUDY level")

    for how, count in (("C-GET", 2), ("C-MOVE", 1)):
        ok = [line for line in audit_lines(daemon, how)
              if "outcome=success" in line and f'detail="instances={len(stored)}' in line]
        if len(ok) != count:
            lib.fail(f"expected {count} {how} audit lines with outcome=success and instances={len(stored)}:\n"
                     + "\n".join(audit_lines(daemon, how)))

    # A patient name wildcard (PN: any case), and the PATIENT level refused under Study Root.
    found = lib.run(["findscu", "-P", "-aec", daemon.ae_title, "127.0.0.1", str(daemon.dicom_port),
                     "-k", "QueryRetrieveLevel=PATIENT", "-k", "PatientID", "-k", "PatientName=synth*"])
    wildcard = responses(found.stdout + found.stderr)
    if [r.get(PATIENT_ID) for r in wildcard] != [patient]:
        lib.fail(f"findscu -P PatientName=synth* found {wildcard}")
    refused = lib.run(["findscu", "-v", "-S", "-aec", daemon.ae_title, "127.0.0.1", str(daemon.dicom_port),
                       "-k", "QueryRetrieveLevel=PATIENT", "-k", "PatientID"], check=False)
    if "Final Find Response (Error: DataSetDoesNotMatchSOPClass)" not in refused.stdout + refused.stderr:
        lib.fail("findscu -S at the PATIENT level was not refused with 0xA900:\n" + refused.stderr[-2000:])

    # A requester that can take nothing: RLE leads its one storage context.
    nothing = lib.fresh_dir(os.path.join(work, "nothing"))
    before = len(daemon.lines)
    r = lib.run(["getscu", "-d", "+xr", "-aec", daemon.ae_title, "127.0.0.1", str(daemon.dicom_port),
                 "-k", "QueryRetrieveLevel=STUDY", "-k", f"StudyInstanceUID={study}", "-od", nothing], check=False)
    output = r.stdout + r.stderr
    if lib.dicom_files(nothing):
        lib.fail(f"getscu +xr received {len(lib.dicom_files(nothing))} files, none expected")
    if "0xa702" not in output or f"Number of Failed Suboperations    : {len(stored)}" not in output:
        lib.fail("getscu +xr: expected 0xA702 with every sub-operation failed:\n" + output[-3000:])
    if not re.search(r"\[1\.2\.840\.10008\.5\.1\.4\.1\.1\.77\.1\.6 1\.2\.840\.10008\.[\d.]+ no context\]", output):
        lib.fail("getscu +xr: no Error Comment naming the SOP class and the stored syntax:\n" + output[-3000:])
    if "Release Failed" in output or "P-Data PDU arrived" in output:
        lib.fail("getscu +xr: the association release failed:\n" + output[-3000:])
    lib.wait_until(lambda: any("how=C-GET" in line and "outcome=failure" in line
                               for line in list(daemon.lines)[before:]), 10, "the failed C-GET's audit line")
    later = list(daemon.lines)[before:]
    failed_lines = [line for line in later if "event=retrieve_instance_failed" in line]
    if len(failed_lines) != len(stored) or not all("sop_instance_uid=" in line and "reason=" in line
                                                   for line in failed_lines):
        lib.fail(f"expected {len(stored)} event=retrieve_instance_failed lines naming the instance and why:\n"
                 + "\n".join(later[-20:]))
    audit = [line for line in later if "how=C-GET" in line and "outcome=failure" in line]
    if f"failed={len(stored)}" not in audit[0] or "completed=0" not in audit[0]:
        lib.fail(f"the failed C-GET's audit line lacks its counts: {audit[0]}")
    print(f"getscu +xr: {len(stored)} failed sub-operations, clean release, audit: {audit[0][-160:]}")

    code = daemon.stop()
    if code != 0:
        lib.fail(f"scalestaind exited {code} after SIGTERM; log:\n" + daemon.log())


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
