"""mkdocs hook: each term of ``docs/glossary.md`` is linked to its definition at its first use on every
other page, in the prose (never in code, headings, links, images, HTML or indented blocks), at build
time; the Markdown files are left as they are.

:data:`TERMS` says which words stand for which glossary heading; a heading without an entry, or an
entry without its heading, fails the build, so the two cannot drift apart.
"""

from __future__ import annotations

import posixpath
import re

#: glossary heading -> the words (a regular expression, matched as whole words) that use the term
TERMS = {
    "Anchored": r"anchored",
    "Around-the-wall pairs, detour": r"around-the-wall pairs?|detours?",
    "Around-the-wall set": r"around-the-wall set",
    "Bellman floor": r"Bellman floor",
    "Cap gap": r"cap gap",
    "Composed target, composition": r"composed targets?",
    "Fixed evaluation set": r"fixed (?:evaluation )?set",
    "Generator": r"(?-i:Generator)",
    "Grounding": r"grounding(?: update| step)?",
    "In-sample subgoals": r"in-sample(?: subgoals?)?",
    "Junction": r"junctions?(?: cost| gap)?",
    "Oracle": r"oracle",
    "Pins": r"pins|pinned",
    "Policy audit columns": r"policy audit",
    "Stall escapes": r"stall escapes?",
    "Straight push": r"straight push",
    "Twin critics": r"twin critics?",
    "Value truth, value-truth buckets": r"value truth",
    "Whole-run buffer": r"whole-run buffer",
}
GLOSSARY = "glossary.md"
#: spans never touched: inline code, images and links, HTML tags, bare URLs
PROTECTED = re.compile(r"`[^`]*`|!?\[[^\]]*\]\([^)]*\)|<[^>]+>|https?://\S+")


def slug(heading: str) -> str:
    """The anchor mkdocs gives a heading (python-markdown's ``toc`` slugify)."""
    return re.sub(r"[\s]+", "-", re.sub(r"[^\w\s-]", "", heading).strip().lower())


def headings(glossary: str) -> list[str]:
    return [line[3:].strip() for line in glossary.splitlines() if line.startswith("## ")]


def link_terms(markdown: str, href: str) -> str:
    """``markdown`` with each term's first use linked to ``href#anchor`` (``href``: the glossary page,
    relative to the page)."""
    patterns = [(re.compile(rf"(?i)(?<![\w-])(?:{words})(?![\w-])"), f"{href}#{slug(h)}")
                for h, words in TERMS.items()]
    done: set[str] = set()
    out, fenced = [], False
    for line in markdown.splitlines(keepends=True):
        stripped = line.lstrip()
        if stripped.startswith(("```", "~~~")):
            fenced = not fenced
        if (fenced or stripped.startswith(("```", "~~~", "#", "???", "!!!", "<!--", "|---", "| ---"))
                or line.startswith("    ") or not stripped):
            out.append(line)
            continue
        out.append(_link_line(line, patterns, done))
    return "".join(out)


def _link_line(line: str, patterns, done: set[str]) -> str:
    parts: list[tuple[str, bool]] = []  # (text, protected)
    at = 0
    for m in PROTECTED.finditer(line):
        parts += [(line[at:m.start()], False), (m.group(0), True)]
        at = m.end()
    parts.append((line[at:], False))
    for pattern, target in patterns:
        if target in done:
            continue
        for i, (text, protected) in enumerate(parts):
            m = None if protected else pattern.search(text)
            if m:
                parts[i:i + 1] = [(text[:m.start()], False), (f"[{m.group(0)}]({target})", True),
                                  (text[m.end():], False)]
                done.add(target)
                break
    return "".join(text for text, _ in parts)


def on_page_markdown(markdown: str, page, config, files) -> str:
    src = page.file.src_uri
    if src == GLOSSARY:
        found = set(headings(markdown))
        if found != set(TERMS):
            raise ValueError(f"docs/hooks/glossary_links.py TERMS and the glossary's headings differ: "
                             f"no pattern for {sorted(found - set(TERMS))}, no heading for "
                             f"{sorted(set(TERMS) - found)}")
        return markdown
    return link_terms(markdown, posixpath.relpath(GLOSSARY, posixpath.dirname(src) or "."))
