"""The systemd unit's exposure score must not rise above MAX_EXPOSURE.

`systemd-analyze security --offline=yes deploy/scalestaind.service` (systemd 252, Debian 12) rates the
unit's sandboxing from 0 (locked down) to 10 (fully exposed). This test fails when the unit scores higher
than MAX_EXPOSURE, i.e. when a change loosened its hardening. The bound lives here, not in the docs' prose
(docs/operator.md and the unit's comment quote the same score for readers; lower all three together when the
hardening improves). So that the measurement itself is known to react, a copy of the unit without its
ProtectSystem/ProtectHome/PrivateUsers lines must score higher.
"""
import os
import re
import shutil
import subprocess
import sys

sys.dont_write_bytecode = True
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scalestain_testlib as lib  # noqa: E402

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
UNIT = os.path.join(ROOT, "deploy", "scalestaind.service")
# The unit's score today (docs/operator.md and the unit's closing comment quote it).
MAX_EXPOSURE = 1.2


def exposure(unit):
    r = subprocess.run(["systemd-analyze", "security", "--offline=yes", "--no-pager", unit],
                       capture_output=True, text=True, timeout=120)
    m = re.search(r"Overall exposure level for \S+: ([0-9.]+)", r.stdout + r.stderr)
    if not m:
        lib.fail(f"systemd-analyze security printed no exposure level (exit {r.returncode}):\n{r.stdout}{r.stderr}")
    return float(m.group(1))


def main():
    args = lib.parse_args()
    if shutil.which("systemd-analyze") is None:
        lib.fail("systemd-analyze not installed (apt-get install systemd)")
    score = exposure(UNIT)
    print(f"deploy/scalestaind.service: exposure {score} (bound: {MAX_EXPOSURE})")
    if score > MAX_EXPOSURE:
        lib.fail(f"the unit's exposure rose to {score}, above {MAX_EXPOSURE}: restore its hardening "
                 "(or justify the new score and update MAX_EXPOSURE, docs/operator.md and the unit's comment)")

    os.makedirs(args.work, exist_ok=True)
    loosened = os.path.join(args.work, "scalestaind.service")
    with open(UNIT) as f, open(loosened, "w") as out:
        out.writelines(line for line in f if not re.match(r"(ProtectSystem|ProtectHome|PrivateUsers)=", line))
    worse = exposure(loosened)
    if worse <= score:
        lib.fail(f"a unit without ProtectSystem/ProtectHome/PrivateUsers scored {worse}, not above {score}: "
                 "the measurement does not see the hardening")
    print(f"without ProtectSystem/ProtectHome/PrivateUsers: {worse}")
    print("all checks passed")


if __name__ == "__main__":
    main()
