#!/usr/bin/env python3
"""Checks the links of the built mdBook (scripts/build-book.sh runs it).

    python3 scripts/check_book_links.py target/book/html

Every relative `href`/`src` in the book's chapter pages must name a file (or
directory) inside the book, and every `#anchor` pointing into an HTML page
must be an `id` of that page. Links with a scheme (`https:`, `mailto:`) are
not checked. mdBook's own pages and assets (`print.html`, `toc.html`,
`404.html`, the theme, search and font files) are not scanned; their links are
mdBook's. Exits 1 listing every broken `page: link`, 2 on bad usage.
Standard library only.
"""

from __future__ import annotations

import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

# Pages mdBook writes besides the chapters: not scanned.
MDBOOK_PAGES = {"print.html", "toc.html", "404.html"}
# mdBook's own directories in the output: not scanned.
MDBOOK_DIRS = {"css", "FontAwesome", "fonts", "theme"}
# Fewer checked links than this means the scan is blind, not that all is well.
MIN_LINKS = 100


class Page(HTMLParser):
    """Collects a page's link targets and its element ids."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.links: list[str] = []
        self.ids: set[str] = set()

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        for name, value in attrs:
            if value is None:
                continue
            if name == "id":
                self.ids.add(value)
            elif name == "name" and tag == "a":
                self.ids.add(value)
            elif name in ("href", "src") and tag in ("a", "img", "link", "script"):
                self.links.append(value)


def parse(path: Path) -> Page:
    page = Page()
    page.feed(path.read_text(encoding="utf-8"))
    return page


def chapter_pages(root: Path) -> list[Path]:
    pages = []
    for p in sorted(root.rglob("*.html")):
        rel = p.relative_to(root)
        if rel.parts[0] in MDBOOK_DIRS or (len(rel.parts) == 1 and rel.name in MDBOOK_PAGES):
            continue
        pages.append(p)
    return pages


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: " + __doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    root = Path(argv[1]).resolve()
    if not (root / "index.html").is_file():
        print(f"{root}: no index.html; build the book first (scripts/build-book.sh)", file=sys.stderr)
        return 2
    ids: dict[Path, set[str]] = {}
    broken: list[str] = []
    checked = 0
    pages = chapter_pages(root)
    for page_path in pages:
        page = parse(page_path)
        ids.setdefault(page_path, page.ids)
        for link in page.links:
            parts = urlsplit(link)
            if parts.scheme or parts.netloc or link.startswith("//"):
                continue
            where = f"{page_path.relative_to(root)}: {link}"
            if parts.path.startswith("/"):
                broken.append(f"{where}: absolute path")
                continue
            target = (page_path.parent / unquote(parts.path)).resolve() if parts.path else page_path
            try:
                target.relative_to(root)
            except ValueError:
                broken.append(f"{where}: leaves the book")
                continue
            if not target.exists():
                broken.append(f"{where}: {target.relative_to(root)} is not in the book")
                continue
            checked += 1
            if parts.fragment and target.suffix == ".html":
                if target not in ids:
                    ids[target] = parse(target).ids
                if unquote(parts.fragment) not in ids[target]:
                    broken.append(f"{where}: no id `{parts.fragment}` in {target.relative_to(root)}")
    if broken:
        print(f"{len(broken)} broken link(s) in the book {root}:", file=sys.stderr)
        for b in broken:
            print(f"  {b}", file=sys.stderr)
        return 1
    if checked < MIN_LINKS:
        print(f"only {checked} links checked in {len(pages)} pages of {root}: the scan is blind", file=sys.stderr)
        return 1
    print(f"the book's links resolve: {checked} links in {len(pages)} pages")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
