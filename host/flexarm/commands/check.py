"""`flexarm check CONFIG`: validate a config and print its kind and hash.

Everything any command refuses before its work is refused here too: the fields, their ranges
and the rules between them, and for a rack_arm config with a [sil] section the scenario
bounds that depend on the task (what `flexarm sil` checks before it builds anything).
"""

from __future__ import annotations

from .. import config


def add_parser(sub):
    p = sub.add_parser("check", help="validate a config file")
    p.add_argument("config", help="TOML config file")
    p.set_defaults(run=run, prepare=prepare)
    return p


def prepare(args):
    cfg = config.load(args.config)
    if cfg.kind == "rack_arm":
        config.task_rules(cfg.to_dict())
    if cfg.kind == "rack_arm" and "sil" in cfg:
        from ..sil.harness import sil_settings
        from .sil import check_sil_bounds

        check_sil_bounds(cfg, sil_settings(cfg))
    return cfg


def run(args) -> int:
    cfg = prepare(args)
    print(f"{args.config}: ok (kind {cfg.kind}, hash {cfg.hash[:16]})")
    return 0
