# Sourced by scripts/test.sh and scripts/demo.sh: makes `python3` one that pip may install into. A Python
# that its distribution manages (PEP 668: Debian's and Ubuntu's system python3 refuse `pip install`) gets a
# virtual environment in .venv/ instead, created once and reused; any other Python (a venv, pyenv, conda) is
# used as it is.
if [ -z "${VIRTUAL_ENV:-}" ] && python3 - <<'PY'
import os, sys, sysconfig
managed = os.path.exists(os.path.join(sysconfig.get_path("stdlib"), "EXTERNALLY-MANAGED"))
sys.exit(0 if managed and sys.prefix == sys.base_prefix else 1)
PY
then
    if [ ! -x .venv/bin/python3 ]; then
        echo "note: this python3 is managed by the system (PEP 668); installing into .venv/ instead"
        python3 -m venv .venv || {
            echo "error: python3 -m venv failed; install the venv module (Debian: apt-get install python3-venv)" >&2
            exit 2
        }
    fi
    # shellcheck disable=SC1091
    . .venv/bin/activate
fi
