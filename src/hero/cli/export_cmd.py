"""`hero export policy`: π_t as ONNX with its contract (``policy.onnx`` + ``policy.json``)."""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("export", help="export a trained model for deployment")
    esub = p.add_subparsers(dest="model", required=True, parser_class=type(p))
    e = esub.add_parser("policy", help="π_t as ONNX with its contract in the metadata (and policy.json)")
    e.add_argument(
        "--checkpoint",
        default=None,
        help="a student.pt from `hero train policy` (default: the policy shipped with HERO)",
    )
    e.add_argument("--out", required=True, help="folder for policy.onnx and policy.json")
    e.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hero.control.policy import load_session, shipped_policy_path
    from hero.errors import InvalidInputError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InvalidInputError(f"--out must be a folder, {out} is a file")
    if args.checkpoint is None:
        src = shipped_policy_path()
        _, meta = load_session(src)  # refuses a shipped model that does not match the robot
        out.mkdir(parents=True, exist_ok=True)
        if src.resolve() != (out / "policy.onnx").resolve():
            shutil.copyfile(src, out / "policy.onnx")
        (out / "policy.json").write_text(json.dumps(meta, indent=2) + "\n")
    else:
        from hero.train.export import export_onnx, load_checkpoint

        model, training = load_checkpoint(args.checkpoint)
        export_onnx(model, out, training | {"checkpoint": str(args.checkpoint)})
        load_session(out / "policy.onnx")
    print(f"wrote {out}/policy.onnx and {out}/policy.json")
    return 0
