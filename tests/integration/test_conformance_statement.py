"""docs/conformance-statement.md says what scalestaind negotiates, and scalestaind negotiates exactly that.

The statement's checked tables are read from the document itself: the accepted presentation contexts (SOP
class UID and transfer syntaxes), the syntaxes named as not accepted, and the implementation identifying
information. One association then proposes, to a daemon on free ports, one presentation context for every
pair of (listed SOP class, any transfer syntax the statement names) and one for each of a few SOP classes that are
not listed (PS3.8 9.3.2.2: one transfer syntax per context, so each pair is answered on its own).
Checked from the A-ASSOCIATE-AC, read field by field (tests/integration/dicom_ul.py):
- every listed pair is accepted with that syntax, and every other pair is refused: a refused syntax with
  "transfer syntaxes not supported", an unlisted SOP class with "abstract syntax not supported";
- the table's order is the node's preference: one context with every listed syntax in reverse order is
  accepted in the first syntax of the table;
- SCP/SCU role selection for the storage class (C-GET) is answered with the SCP role accepted, and in
  that context the peer's order decides, as the statement says;
- the Implementation Class UID, Implementation Version Name and maximum PDU length are the statement's;
- the SOP classes of section 4.2 marked SCP are those of the accepted table;
- a request to another called AE title is rejected permanently (result 1, source 1, reason 7: called AE
  title not recognised), as the acceptance policy says.
As SCU: a synthetic slide is sent and converted with a destination that is a listening socket of this test;
its A-ASSOCIATE-RQ proposes only the SOP classes the statement marks SCU, one transfer syntax per context,
exactly the stored syntaxes of the derived instances (from the index) plus Explicit and Implicit VR Little
Endian, as the proposed-contexts table says. The test answers with a transient rejection.
"""
import os
import re
import socket
import sys
import threading

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import daemon_testlib as lib  # noqa: E402
import dicom_ul as ul  # noqa: E402

STATEMENT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "conformance-statement.md")
CALLING_AE = "E2ECONFORM"
# SOP classes the node does not offer: any of them accepted means the statement (or the node) is wrong.
UNLISTED_SOP_CLASSES = ["1.2.840.10008.5.1.4.1.1.2",       # CT Image Storage
                        "1.2.840.10008.5.1.4.1.1.7",       # Secondary Capture Image Storage
                        "1.2.840.10008.5.1.4.1.2.3.1",     # Patient/Study Only Q/R FIND (retired)
                        "1.2.840.10008.1.20.1"]            # Storage Commitment Push Model
UID = r"\d+(?:\.\d+)+"


def read_statement():
    with open(STATEMENT, encoding="utf-8") as f:
        text = f.read()
    lines = text.splitlines()

    def table_after(marker):
        start = next((i for i, line in enumerate(lines) if line.startswith(marker)), None)
        if start is None:
            lib.fail(f"the statement has no line starting with {marker!r}")
        rows = []
        for line in lines[start + 1:]:
            if not line.strip():
                if rows:
                    break
                continue
            if not line.startswith("|"):
                break
            cells = [c.strip() for c in line.strip("|").split("|")]
            if not set(cells[0]) <= set("-: "):
                rows.append(cells)
        return rows[1:]  # without the header row

    accepted = {}
    for cells in table_after("Accepted presentation contexts (SCP) (*checked*)"):
        syntaxes = re.findall(UID, cells[2])
        if not re.fullmatch(UID, cells[1]) or not syntaxes:
            lib.fail(f"unreadable row of the accepted presentation contexts: {cells}")
        accepted[cells[1]] = syntaxes
    sop_classes = table_after("#### SOP classes")
    sop_classes_scp = {cells[1] for cells in sop_classes if cells[3] == "yes"}
    sop_classes_scu = {cells[1] for cells in sop_classes if cells[2] == "yes"}
    scu_rows = table_after("Proposed presentation contexts (SCU):")
    if [c[1] for c in scu_rows] != ["the stored syntax; 1.2.840.10008.1.2.1; 1.2.840.10008.1.2"]:
        lib.fail(f"the proposed-contexts table says {scu_rows}; this test checks the stored syntax, then Explicit "
                 "and Implicit VR Little Endian")

    paragraph = re.search(r"Not accepted \(\*checked\*[^)]*\):(.*?)\n\n", text, re.S)
    if not paragraph:
        lib.fail("the statement has no 'Not accepted (*checked*' paragraph")
    refused = re.findall(rf"({UID}) \(", paragraph.group(1))

    def value(pattern):
        m = re.search(pattern, text)
        if not m:
            lib.fail(f"the statement does not say {pattern!r}")
        return m.group(1)

    identity = {"implementation_class_uid": value(rf"Implementation Class UID ({UID})"),
                "implementation_version_name": value(r"Implementation Version Name `([^`]+)`"),
                "max_pdu": int(value(r"maximum PDU size the node\s+receives is (\d+) bytes"))}
    return accepted, refused, sop_classes_scp, sop_classes_scu, identity


class RecordingPeer:
    """A TCP listener that reads the first A-ASSOCIATE-RQ sent to it and answers A-ASSOCIATE-RJ (transient,
    no reason given), so the daemon's proposal can be read field by field."""

    def __init__(self):
        self.sock = socket.create_server(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.request = None
        self.received = threading.Event()
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        conn, _ = self.sock.accept()
        with conn:
            conn.settimeout(30)
            pdu_type, body = ul.recv_pdu(conn)
            if pdu_type == ul.A_ASSOCIATE_RQ:
                self.request = ul.parse_associate_rq(body)
                ul.send_pdu(conn, ul.A_ASSOCIATE_RJ, bytes([0, 2, 1, 1]))  # transient, service user, no reason
        self.received.set()


def body(args, procs):
    lib.require_tools("echoscu")  # lib.Daemon waits for the daemon with a C-ECHO
    accepted, refused, sop_classes_scp, sop_classes_scu, identity = read_statement()
    if len(accepted) < 5 or len(refused) < 2:
        lib.fail(f"the statement lists only {len(accepted)} SOP classes and {len(refused)} refused syntaxes")
    if sop_classes_scp != set(accepted):
        lib.fail(f"section 4.2 lists as SCP {sorted(sop_classes_scp)}, the accepted table {sorted(accepted)}")
    overlap = {ts for syntaxes in accepted.values() for ts in syntaxes} & set(refused)
    if overlap:
        lib.fail(f"the statement lists {overlap} as both accepted and not accepted")
    work = lib.fresh_dir(args.work)
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage")))
    log_tail = lambda: "; daemon log:\n" + daemon.log(20)  # noqa: E731

    # Every (abstract syntax, proposed syntaxes, expected answer, preference test?) to propose. One association
    # carries at most 128 presentation contexts (odd IDs 1-255), so they are proposed in as many associations
    # as needed.
    cases = []
    # Every syntax the statement names anywhere, for every class: a syntax one class accepts is a
    # candidate the others must refuse unless their row lists it.
    every_syntax = list(dict.fromkeys([ts for syntaxes in accepted.values() for ts in syntaxes] + refused))
    for sop_class, syntaxes in accepted.items():
        for ts in every_syntax:
            cases.append((sop_class, [ts], (ul.ACCEPTANCE, ts) if ts in syntaxes
                          else (ul.TRANSFER_SYNTAXES_NOT_SUPPORTED, None), False))
    for sop_class in UNLISTED_SOP_CLASSES:
        cases.append((sop_class, [list(accepted.values())[0][0]], (ul.ABSTRACT_SYNTAX_NOT_SUPPORTED, None), False))
    for sop_class, syntaxes in accepted.items():
        cases.append((sop_class, list(reversed(syntaxes)), (ul.ACCEPTANCE, syntaxes[0]), True))
    storage_class = next(s for s, syntaxes in accepted.items() if len(syntaxes) > 2)

    def associate(contexts, roles=()):
        try:
            kind, answer = ul.negotiate(daemon.dicom_port, daemon.ae_title, CALLING_AE, contexts, roles=roles)
        except OSError as e:
            lib.fail(f"negotiating {len(contexts)} presentation contexts failed: {e}" + log_tail())
        if kind != "AC":
            lib.fail(f"the association was rejected: {answer}" + log_tail())
        return answer

    wrong = []
    for first in range(0, len(cases), 128):
        batch = cases[first:first + 128]
        contexts = {2 * i + 1: (sop_class, syntaxes) for i, (sop_class, syntaxes, _, _) in enumerate(batch)}
        answer = associate(contexts)
        for i, (sop_class, syntaxes, expected, preference) in enumerate(batch):
            got = answer["contexts"].get(2 * i + 1)
            if got != expected:
                what = "in preference order test" if preference else ""
                wrong.append(f"{sop_class} with {syntaxes} {what}: answered {got}, statement says {expected}")
    if wrong:
        lib.fail(f"{len(wrong)} of {len(cases)} presentation contexts differ from the statement:\n  "
                 + "\n  ".join(wrong))
    print(f"{len(cases)} presentation contexts in {(len(cases) + 127) // 128} associations answered as the "
          f"statement says ({sum(1 for _, _, (r, _), _ in cases if r == ul.ACCEPTANCE)} accepted)")

    # A C-GET peer asks for the SCP role for itself; the node then sends, so the peer's order decides.
    reversed_syntaxes = list(reversed(accepted[storage_class]))
    answer = associate({1: (storage_class, reversed_syntaxes)}, roles=[(storage_class, 1, 1)])
    scu_role, scp_role = answer["roles"].get(storage_class, (None, None))
    if scp_role != 1:
        lib.fail(f"role selection for {storage_class} answered {answer['roles']}: the SCP role (C-GET) is not "
                 "accepted")
    if answer["contexts"].get(1) != (ul.ACCEPTANCE, reversed_syntaxes[0]):
        lib.fail(f"with the SCP role for the peer, {reversed_syntaxes} was answered {answer['contexts'].get(1)}, "
                 f"expected the peer's first, {reversed_syntaxes[0]}")
    for key, value in identity.items():
        if answer[key] != value:
            lib.fail(f"the A-ASSOCIATE-AC has {key} {answer[key]!r}, the statement says {value!r}")
    print(f"role selection and implementation identity as stated: {identity}")

    kind, answer = ul.negotiate(daemon.dicom_port, "NOT" + daemon.ae_title[:13], CALLING_AE,
                                {1: (list(accepted)[0], [list(accepted.values())[0][0]])})
    if kind != "RJ" or answer != (1, 1, 7):
        lib.fail(f"another called AE title was answered {kind} {answer}, expected a permanent rejection "
                 "(1, 1, 7)" + log_tail())
    print("another called AE title is rejected permanently")
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")

    # As SCU: what the daemon proposes to a destination for the derived series.
    peer = RecordingPeer()
    slide = lib.synth(args.cli, os.path.join(work, "slide"), 700, 500, "--seed", "5")
    series = str(lib.read(slide[0], pixels=False).SeriesInstanceUID)
    daemon = lib.Daemon(args, procs, lib.fresh_dir(os.path.join(work, "storage-scu")),
                        settings=["jobs.stable_seconds=1", "destinations.peer.ae_title=PEER",
                                  "destinations.peer.host=127.0.0.1", f"destinations.peer.port={peer.port}"])
    lib.storescu(daemon.dicom_port, slide)
    daemon.wait_jobs_finished({series}, 300)
    if not peer.received.wait(120) or peer.request is None:
        lib.fail("the daemon sent no A-ASSOCIATE-RQ to its destination" + log_tail())
    with daemon.index() as db:
        stored = {r[0] for r in db.execute("SELECT DISTINCT transfer_syntax_uid FROM instances WHERE origin = 'derived'")}
    if not stored:
        lib.fail("no derived instance in the index")
    proposed = peer.request["contexts"]
    if peer.request["called_ae"] != "PEER":
        lib.fail(f"the daemon called {peer.request['called_ae']!r}, not the destination's PEER")
    multi = {pc_id: c for pc_id, c in proposed.items() if len(c[1]) != 1}
    if multi:
        lib.fail(f"contexts with more than one transfer syntax, the statement says one each: {multi}")
    classes = {abstract for abstract, _ in proposed.values()}
    if not classes <= sop_classes_scu:
        lib.fail(f"the daemon proposed {sorted(classes - sop_classes_scu)}, which the statement does not mark SCU")
    syntaxes = {ts for _, (ts,) in proposed.values()}
    expected_syntaxes = stored | {"1.2.840.10008.1.2.1", "1.2.840.10008.1.2"}
    if syntaxes != expected_syntaxes:
        lib.fail(f"the daemon proposed {sorted(syntaxes)} for derived instances stored in {sorted(stored)}, "
                 f"the statement says {sorted(expected_syntaxes)}")
    print(f"as SCU: {len(proposed)} contexts of {sorted(classes)} in {sorted(syntaxes)}, as stated")
    if daemon.stop() != 0:
        lib.fail("scalestaind did not exit 0 after SIGTERM")


if __name__ == "__main__":
    lib.run_test(body, lib.parse_args())
