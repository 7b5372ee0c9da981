# Shared by the peer-comparison scripts in benches/ (sourced, not run).

# venv DIR IMPORTS PACKAGE...: makes DIR a throwaway virtualenv in which
# `import IMPORTS` works, installing PACKAGE... from PyPI when it does not yet.
venv() {
  local dir=$1 imports=$2
  shift 2
  if ! "$dir/bin/python" -c "import $imports" 2>/dev/null; then
    python3 -m venv "$dir"
    "$dir/bin/pip" install -q "$@"
  fi
}

# jphmm_binary: sets JP to the jphmm binary: JP as given, or a release build's.
jphmm_binary() {
  if [ -z "${JP:-}" ]; then
    cargo build --release --quiet
    JP=${CARGO_TARGET_DIR:-target}/release/jphmm
  fi
}
