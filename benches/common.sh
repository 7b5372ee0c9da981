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

# dlib_setup VENV WORK: a throwaway virtualenv VENV with dlib (PyPI `dlib-bin`), numpy
# and pillow; sets PY to its python and MODEL to dlib's 68-point shape predictor in
# WORK, taken from the `face-recognition-models` sdist on PyPI when missing.
dlib_setup() {
  local venv=$1 work=$2
  venv "$venv" "dlib, numpy, PIL" dlib-bin numpy pillow
  PY="$venv/bin/python"
  MODEL="$work/shape_predictor_68_face_landmarks.dat"
  if [ ! -f "$MODEL" ]; then
    "$venv/bin/pip" download -q --no-binary :all: --no-deps -d "$work/sdist" face-recognition-models
    tar -xzf "$work"/sdist/face_recognition_models-*.tar.gz -C "$work/sdist" --wildcards '*/shape_predictor_68_face_landmarks.dat'
    find "$work/sdist" -name shape_predictor_68_face_landmarks.dat -exec mv {} "$MODEL" \;
  fi
}
