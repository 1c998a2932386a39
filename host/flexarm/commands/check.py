"""`flexarm check CONFIG`: validate a config and print its kind and hash."""

from __future__ import annotations

from .. import config


def add_parser(sub):
    p = sub.add_parser("check", help="validate a config file")
    p.add_argument("config", help="TOML config file")
    p.set_defaults(run=run)
    return p


def run(args) -> int:
    cfg = config.load(args.config)
    print(f"{args.config}: ok (kind {cfg.kind}, hash {cfg.hash[:16]})")
    return 0
