#!/usr/bin/env bash
# Sanitizer and fuzzing stages of tests/run_all.sh (docs/robustness.md). Each subcommand builds what
# it needs in its own build folder (never build/, never addon/scanquad/_native*.so).
#
#   bash native/fuzz/sanitize.sh asan          ASan+UBSan build (g++, -O1 -g1) in build-asan/, then ctest
#   bash native/fuzz/sanitize.sh asan-pytest   a representative part of the Python tests (see
#                                              ASAN_PYTEST_FILES) against build-asan's module,
#                                              with libasan preloaded
#   bash native/fuzz/sanitize.sh fuzz [SECS]   libFuzzer build (clang) in build-fuzz/, then each harness
#                                              for SECS seconds (default 45), both at once, from the seeds
#                                              in tests/fuzz_corpus/<harness>/
#   bash native/fuzz/sanitize.sh campaign [SECS] [JOBS]
#                                              a long run (default 3600 s per harness, JOBS processes
#                                              each, default 1) with a persistent corpus in
#                                              build-fuzz/corpus/<harness>/; findings land in
#                                              build-fuzz/findings/
# Environment: SCANQUAD_JOBS (build jobs, default 2).
set -uo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT" || exit 1
PYTHON=/usr/bin/python3
JOBS="${SCANQUAD_JOBS:-2}"
HARNESSES=(fuzz_pipeline fuzz_readers)

say() { printf 'sanitize: %s\n' "$*"; }

# configure_build DIR TARGETS... -- CMAKE_ARGS... : configure once, then build the targets.
configure_build() {
    local dir=$1
    shift
    local targets=()
    while [[ $# -gt 0 && $1 != -- ]]; do targets+=("$1"); shift; done
    shift
    mkdir -p "$dir/logs"
    if [[ ! -f "$dir/CMakeCache.txt" ]]; then
        say "configure $dir ..."
        if ! cmake -S "$ROOT" -B "$dir" -DPYBIND11_FINDPYTHON=ON -DPython_EXECUTABLE="$PYTHON" "$@" \
                >"$dir/logs/configure.log" 2>&1; then
            tail -n 30 "$dir/logs/configure.log" >&2
            return 1
        fi
    fi
    local start=$SECONDS target_args=()
    for t in "${targets[@]}"; do target_args+=(--target "$t"); done
    say "build $dir (${targets[*]:-all}) ..."
    if ! cmake --build "$dir" -j"$JOBS" "${target_args[@]}" >"$dir/logs/build.log" 2>&1; then
        grep -E -m 20 'error|undefined reference' "$dir/logs/build.log" >&2 || tail -n 30 "$dir/logs/build.log" >&2
        return 1
    fi
    say "built in $((SECONDS - start)) s"
}

asan_module_dir() { printf '%s\n' "$ROOT/build-asan/python/scanquad"; }

build_asan() {
    # -g1: line tables only, so the reports name file and line (full -g made the build 13% slower).
    configure_build "$ROOT/build-asan" -- -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1" -DSCANQUAD_SANITIZE=address,undefined \
        -DSCANQUAD_MODULE_DIR="$(asan_module_dir)" || return 1
    # The package's .py files next to the sanitized module: copies, refreshed on every run (links
    # would let a copy into this folder overwrite the sources).
    local f
    for f in "$ROOT"/addon/scanquad/*.py "$ROOT"/addon/scanquad/*.pyi; do
        [[ -e $f ]] || continue
        rm -f "$(asan_module_dir)/$(basename "$f")"
        cp "$f" "$(asan_module_dir)/"
    done
    return 0
}

asan_env() {
    export ASAN_OPTIONS="detect_leaks=0:abort_on_error=1:detect_stack_use_after_return=0${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
    export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
}

cmd_asan() {
    build_asan || return 1
    asan_env
    ctest --test-dir "$ROOT/build-asan" --output-on-failure --no-tests=error -j"$JOBS" --timeout 600
}

# Under ASan the whole Python suite takes four minutes on 2 cores: CI runs the API, bad-input,
# hostile-input, file-reader, thread and self-intersection tests, which drive every stage and every
# error path.
ASAN_PYTEST_FILES=(tests/python/test_api.py tests/python/test_bad_input.py tests/python/test_hostile.py
                   tests/python/test_hostile_files.py tests/python/test_threads.py
                   tests/python/test_self_intersection.py)

cmd_asan_pytest() {
    build_asan || return 1
    asan_env
    local libasan libstdcxx
    libasan="$(g++ -print-file-name=libasan.so)"
    libstdcxx="$(g++ -print-file-name=libstdc++.so)"
    [[ -f $libasan ]] || { say "no libasan.so from g++"; return 1; }
    # libstdc++ preloaded too: else ASan's __cxa_throw interceptor finds no real __cxa_throw
    # (CPython does not link libstdc++) and the first C++ exception aborts.
    # Import scanquad from build-asan first: sys.modules then keeps it even where a test puts
    # addon/ on sys.path, and the check below makes sure the sanitized module is the one loaded.
    LD_PRELOAD="$libasan $libstdcxx" PYTHONPATH="$(dirname "$(asan_module_dir)")" "$PYTHON" -c '
import sys, pytest, scanquad
native = scanquad.api._load_native()
assert native.__file__.startswith(sys.argv[1]), native.__file__
sys.exit(pytest.main(["-q", "-p", "no:cacheprovider"] + sys.argv[2:]))
' "$(asan_module_dir)" "${ASAN_PYTEST_FILES[@]}"
}

build_fuzz() {
    command -v clang++ >/dev/null || { say "clang++ not found (Debian packages clang, libclang-rt-14-dev)"; return 1; }
    configure_build "$ROOT/build-fuzz" "${HARNESSES[@]}" -- -DCMAKE_CXX_COMPILER=clang++ -DSCANQUAD_FUZZ=ON \
        -DSCANQUAD_TESTS=OFF -DSCANQUAD_WERROR=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo \
        "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g" -DSCANQUAD_MODULE_DIR="$ROOT/build-fuzz/python/scanquad"
}

# run_harness NAME SECONDS WORKDIR [extra libFuzzer flags]
run_harness() {
    local name=$1 secs=$2 work=$3
    shift 3
    mkdir -p "$work/corpus" "$work/findings"
    # -timeout: the corpus's slowest input (seed-fillup-wide-radius, 2 s in the release build)
    # takes about 140 s in this -O1 instrumented build; only an input slower than 300 s is a hang.
    "$ROOT/build-fuzz/$name" -max_total_time="$secs" -timeout=300 -rss_limit_mb=2048 -print_final_stats=1 \
        -artifact_prefix="$work/findings/" "$@" "$work/corpus" "$ROOT/tests/fuzz_corpus/$name" \
        >"$work/fuzz.log" 2>&1
    local rc=$?
    printf '  %-14s rc=%d  %s\n' "$name" "$rc" \
        "$(grep -E '^stat::number_of_executed_units|^stat::average_exec_per_sec' "$work/fuzz.log" | tr '\n' ' ')"
    if [[ $rc -ne 0 ]]; then
        grep -E -m 5 'ERROR|finding|SUMMARY' "$work/fuzz.log" | sed 's/^/    /'
        ls "$work/findings" | sed 's/^/    finding: /'
        say "keep a fixed finding as a regression input: cp $work/findings/<file> tests/fuzz_corpus/$name/"
    fi
    return $rc
}

cmd_fuzz() {
    local secs=${1:-45}
    build_fuzz || return 1
    local base pids=() rc=0 name
    base="$(mktemp -d /tmp/scanquad-fuzz.XXXXXX)"
    say "fuzzing each harness for $secs s (work folder $base)"
    for name in "${HARNESSES[@]}"; do
        run_harness "$name" "$secs" "$base/$name" &
        pids+=($!)
    done
    for p in "${pids[@]}"; do wait "$p" || rc=1; done
    [[ $rc -eq 0 ]] && rm -rf "$base"
    return $rc
}

cmd_campaign() {
    local secs=${1:-3600} jobs=${2:-1} name pids=() rc=0
    build_fuzz || return 1
    for name in "${HARNESSES[@]}"; do
        local extra=()
        [[ $jobs -gt 1 ]] && extra=(-jobs="$jobs" -workers="$jobs")
        run_harness "$name" "$secs" "$ROOT/build-fuzz/campaign/$name" "${extra[@]}" &
        pids+=($!)
    done
    for p in "${pids[@]}"; do wait "$p" || rc=1; done
    return $rc
}

case "${1:-}" in
    asan) cmd_asan ;;
    asan-pytest) cmd_asan_pytest ;;
    fuzz) shift; cmd_fuzz "$@" ;;
    campaign) shift; cmd_campaign "$@" ;;
    *) sed -n '2,16p' "${BASH_SOURCE[0]}"; exit 2 ;;
esac
