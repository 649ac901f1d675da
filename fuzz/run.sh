#!/usr/bin/env bash
# Build the fuzz driver against a generated bundle with ASan + UBSan and run it.
# usage: fuzz/run.sh BUNDLE_C_DIR INPUTS [SEED [FEEDFORWARD [ADAPT [OBSERVER]]]]   (0 or 1 each, default the bundle's)
set -euo pipefail
bundle="$1"; inputs="$2"; seed="${3:-1}"; ff="${4:-}"; ad="${5:-}"; ob="${6:-}"
here="$(cd "$(dirname "$0")" && pwd)"
out="$here/../build/fuzz/$(basename "$(dirname "$bundle")")-$(grep -q 'typedef float' "$bundle/tsa_types.h" && echo float || echo double)${ff:+-ff$ff}${ad:+-ad$ad}${ob:+-ob$ob}"
mkdir -p "$out"
gcc -std=c99 -g -O1 -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all \
    -Wall -Wextra -Werror ${ff:+-DTSA_FEEDFORWARD=$ff} ${ad:+-DTSA_ADAPT=$ad} ${ob:+-DTSA_OBSERVER=$ob} -I "$bundle" "$here/fuzz_step.c" "$bundle/tsa_controller.c" "$bundle/triad_model.c" -lm -o "$out/fuzz_step"
ASAN_OPTIONS=abort_on_error=1:detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 "$out/fuzz_step" "$inputs" "$seed"
