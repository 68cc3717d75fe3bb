#!/usr/bin/env bash
# Rewrites the file citations in the comments of src/, apps/ and tests/ that name a file which is
# not in the repository under that path:
#   DESIGN.md §n                 -> docs/DESIGN.md §n             (the project's design document)
#   SPECS.md §n                  -> ../shared/docs/SPECS.md §n    (outside the repository)
#   METRICS.md §n (bare)         -> ../shared/docs/METRICS.md §n  (numbered sections: not docs/METRICS.md)
#   data/README.md (bare)        -> ../shared/data/README.md      (the repository's data/ has none)
#   PERFORMANCE.md (bare)        -> docs/PERFORMANCE.md
#   tests/train/runtime_equivalence_test.cpp
#                                -> the runtime_equivalence_test cases of tests/nn/nn_test.cpp
#   (SPECS.md section 7) in tests/fixtures/frechet_ref.py's docstring -> (../shared/docs/SPECS.md section 7)
# Only text after a comment marker is touched: `//` in .cpp / .h files, `#` in .py files (plus the
# one docstring line above). A citation is "bare" when the character before it cannot be part of a
# path (not / . - _ or alphanumeric), so citations that already carry a folder are left alone and
# running the script again changes nothing (idempotent). Prints the files changed (git diff --stat).
#
#   bash scripts/fix_citations.sh          # from anywhere inside the checkout
set -euo pipefail

cd "$(git rev-parse --show-toplevel)"
export LC_ALL=C  # byte-wise matching; "§" is the two bytes C2 A7 in the files and in this script

b='[^/A-Za-z0-9_.-]'  # the character before a bare citation

# sed programs. Each substitution is looped (:label ... t label) so that several citations on one
# line are all rewritten; the greedy `.*` takes the last bare one first, and a rewritten citation is
# preceded by "/" so it never matches again.
cpp_program="
:design
s#^(.*//(.*${b})?)DESIGN\\.md §#\\1docs/DESIGN.md §#
t design
:specs
s#^(.*//(.*${b})?)SPECS\\.md §#\\1../shared/docs/SPECS.md §#
t specs
:metrics
s#^(.*//(.*${b})?)METRICS\\.md §#\\1../shared/docs/METRICS.md §#
t metrics
:readme
s#^(.*//(.*${b})?)data/README\\.md#\\1../shared/data/README.md#
t readme
:perf
s#^(.*//(.*${b})?)PERFORMANCE\\.md#\\1docs/PERFORMANCE.md#
t perf
s#^(.*//.*)tests/train/runtime_equivalence_test\\.cpp#\\1the runtime_equivalence_test cases of tests/nn/nn_test.cpp#
"
py_program="
:specs
s#^(.*\\#(.*${b})?)SPECS\\.md §#\\1../shared/docs/SPECS.md §#
t specs
:design
s#^(.*\\#(.*${b})?)DESIGN\\.md §#\\1docs/DESIGN.md §#
t design
s#\\(SPECS\\.md section ([0-9])#(../shared/docs/SPECS.md section \\1#
"

pattern='DESIGN\.md|SPECS\.md|METRICS\.md|PERFORMANCE\.md|data/README\.md|runtime_equivalence_test\.cpp'
mapfile -t cpp_files < <(grep -rlE --include='*.cpp' --include='*.h' "$pattern" src apps tests || true)
mapfile -t py_files < <(grep -rlE --include='*.py' "$pattern" src apps tests || true)

for f in "${cpp_files[@]}"; do
  sed -E -i "$cpp_program" "$f"
done
for f in "${py_files[@]}"; do
  sed -E -i "$py_program" "$f"
done

# What is left bare (should print nothing).
left=$(grep -rnE --include='*.cpp' --include='*.h' --include='*.py' \
  "(^|${b})(DESIGN\\.md §|SPECS\\.md §|METRICS\\.md §|data/README\\.md|PERFORMANCE\\.md)|tests/train/runtime_equivalence_test\\.cpp|\\(SPECS\\.md section" \
  src apps tests || true)
if [[ -n "$left" ]]; then
  echo "fix_citations.sh: citations left as they were (not in a comment?):" >&2
  echo "$left" >&2
fi

git diff --stat -- src apps tests
