#!/usr/bin/env bash
# Builds the guide as an mdBook: ${CARGO_TARGET_DIR:-target}/book/html/index.html.
#
#   ./scripts/build-book.sh            # installs mdbook if needed, builds, checks links
#   MDBOOK=/path/to/mdbook ./scripts/build-book.sh   # use an mdbook already installed
#
# The book's source is a copy of the repository's files (git ls-files: tracked, and new ones git
# does not ignore),
# so that every relative link of the README and the guide (to a chapter, a
# detailed document, a model card, a crate's source) resolves in the book as it
# does on disk; docs/book/SUMMARY.md goes to the top of that copy and
# docs/book/book.toml next to it. mdbook itself (pinned below) is installed
# once into ${CARGO_TARGET_DIR:-target}/tools with `cargo install --locked`
# (about 2-3 minutes on 2 cores) and reused afterwards. Then
# scripts/check_book_links.py checks that every relative link and #anchor of
# the built HTML resolves inside the book.
set -euo pipefail
cd "$(dirname "$0")/.."

MDBOOK_VERSION="0.5.4"
TARGET="${CARGO_TARGET_DIR:-target}"
BOOK="$TARGET/book"
TOOLS="$TARGET/tools"

if [ -z "${MDBOOK:-}" ]; then
  MDBOOK="$TOOLS/bin/mdbook"
  if ! "$MDBOOK" --version 2>/dev/null | grep -qx "mdbook v$MDBOOK_VERSION"; then
    echo "installing mdbook $MDBOOK_VERSION into $TOOLS (once)"
    # Only the `build` command is used: no `serve`/`watch` (tokio, axum, notify).
    CARGO_TARGET_DIR="$TOOLS/build" cargo install mdbook --version "$MDBOOK_VERSION" \
      --locked --no-default-features --features search --root "$TOOLS" --quiet
    rm -rf "$TOOLS/build"
  fi
fi

if ! git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  echo "build-book.sh stages the book from git ls-files: run it inside a git checkout of bearing-nav" >&2
  exit 1
fi

rm -rf "$BOOK"
mkdir -p "$BOOK/src"
# The repository's files without build outputs or the virtual environment:
# tracked ones, and new ones git does not ignore (a chapter not yet committed);
# files deleted in the work tree are skipped.
git ls-files -z --cached --others --exclude-standard | while IFS= read -r -d '' f; do
  if [ -f "$f" ]; then
    mkdir -p "$BOOK/src/$(dirname "$f")"
    cp "$f" "$BOOK/src/$f"
  fi
done
cp docs/book/SUMMARY.md "$BOOK/src/SUMMARY.md"
cp docs/book/book.toml "$BOOK/book.toml"

"$MDBOOK" build "$BOOK"
"${PYTHON:-python3}" scripts/check_book_links.py "$BOOK/html"
echo "the book: $BOOK/html/index.html"
