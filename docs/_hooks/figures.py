"""mkdocs hook: publish the repository's figures/ (outside docs/) with the site, so that pages
written for GitHub (``../figures/NAME.png``) keep their links in the built site too."""

from __future__ import annotations

import re
from pathlib import Path

from mkdocs.structure.files import File

_ROOT = Path(__file__).resolve().parents[2]
_LINK = re.compile(r"\]\(\.\./figures/")


def on_files(files, config):
    for png in sorted((_ROOT / "figures").rglob("*.png")):
        rel = png.relative_to(_ROOT).as_posix()
        files.append(File(rel, str(_ROOT), config["site_dir"], config["use_directory_urls"]))
    return files


def on_page_markdown(markdown, page, config, files):
    # ../figures/X from docs/PAGE.md is figures/X inside the site; one level deeper for api/ pages
    prefix = "../" * page.file.src_uri.count("/")
    return _LINK.sub(f"]({prefix}figures/", markdown)
