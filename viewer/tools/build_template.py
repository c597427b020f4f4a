#!/usr/bin/env python3
"""Builds viewer/replay.html, the one-file replay page template, from viewer/src/.

    python3 viewer/tools/build_template.py           # writes viewer/replay.html
    python3 viewer/tools/build_template.py --check   # exits 1 if viewer/replay.html is not current

src/template.html holds the page; `/*@inline style.css*/` is replaced by that file and
`/*@inline a.js b.js ...*/` by those files concatenated in one strict-mode function scope. The
result must contain the data marker exactly once (see viewer/README.md, "Making a page").
"""

import argparse
import pathlib
import re
import sys

VIEWER = pathlib.Path(__file__).resolve().parent.parent
SRC = VIEWER / "src"
OUT = VIEWER / "replay.html"
MARKER = "/*RAT_REPLAY_DATA*/"
BANNER = "<!-- Built by viewer/tools/build_template.py from viewer/src/: edit those files, not this one. -->\n"


def build():
    template = (SRC / "template.html").read_text(encoding="utf-8")

    def inline(m):
        names = m.group(1).split()
        parts = []
        for name in names:
            text = (SRC / name).read_text(encoding="utf-8")
            if MARKER in text:
                sys.exit(f"build_template: {name} contains the data marker {MARKER}")
            if name.endswith(".js"):
                low = text.lower()
                for bad in ("</script", "<!--"):
                    if bad in low:
                        sys.exit(f"build_template: {name} contains {bad!r}, which would end or confuse the inline script")
                parts.append(f"// ---- {name}\n{text.rstrip()}\n")
            else:
                parts.append(text.rstrip() + "\n")
        if names[0].endswith(".js"):
            return "(function () {\n'use strict';\n" + "\n".join(parts) + "})();"
        return "\n".join(parts).rstrip("\n")

    html = re.sub(r"/\*@inline ([^*]+)\*/", inline, template)
    if html.count(MARKER) != 1:
        sys.exit(f"build_template: the page must contain {MARKER} exactly once, found {html.count(MARKER)}")
    first, rest = html.split("\n", 1)
    return first + "\n" + BANNER + rest


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--check", action="store_true", help="fail if viewer/replay.html differs from a fresh build")
    args = ap.parse_args()
    html = build()
    if args.check:
        current = OUT.read_text(encoding="utf-8") if OUT.exists() else None
        if current != html:
            print("build_template: viewer/replay.html is not current; run python3 viewer/tools/build_template.py", file=sys.stderr)
            return 1
        print(f"build_template: viewer/replay.html is current ({len(html.encode())} bytes)")
        return 0
    OUT.write_text(html, encoding="utf-8")
    print(f"build_template: wrote {OUT.relative_to(VIEWER.parent)} ({len(html.encode())} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
