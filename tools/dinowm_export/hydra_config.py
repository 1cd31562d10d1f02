"""Reads a DINO-WM run's hydra.yaml (OmegaConf.save output) into nested dicts.

Uses PyYAML when it is installed; otherwise a minimal parser for the subset OmegaConf writes: nested
`key: value` mappings by indentation, block lists (`- item`), inline lists, quoted and plain scalars,
comments. `${a.b}` interpolations whose whole value is one reference are resolved (hydra.yaml may be
saved unresolved); `${oc.env:...}`, `${now:...}` and other resolvers are left as strings.
"""

import re

_INTERP = re.compile(r"^\$\{([A-Za-z0-9_.]+)\}$")


def _scalar(text):
    t = text.strip()
    if t == "" or t in ("null", "~", "Null", "NULL"):
        return None
    if len(t) >= 2 and t[0] == t[-1] and t[0] in "'\"":
        return t[1:-1]
    if t in ("true", "True", "TRUE"):
        return True
    if t in ("false", "False", "FALSE"):
        return False
    if t.startswith("[") and t.endswith("]"):
        inner = t[1:-1].strip()
        return [_scalar(x) for x in inner.split(",")] if inner else []
    if t.startswith("{") and t.endswith("}"):
        inner = t[1:-1].strip()
        out = {}
        for item in filter(None, (x.strip() for x in inner.split(","))):
            k, _, v = item.partition(":")
            out[k.strip()] = _scalar(v)
        return out
    try:
        return int(t)
    except ValueError:
        pass
    try:
        if re.match(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$", t) or t.lower() in (".inf", "-.inf", ".nan"):
            return float(t.replace(".inf", "inf").replace(".nan", "nan"))
    except ValueError:
        pass
    return t


def _strip_comment(line):
    quote = None
    for i, ch in enumerate(line):
        if quote:
            if ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1] in " \t"):
            return line[:i]
    return line


def parse_minimal_yaml(text):
    """Parses the block-style YAML subset described in the module docstring."""
    lines = []
    for raw in text.splitlines():
        line = _strip_comment(raw).rstrip()
        if line.strip() and line.strip() not in ("---", "..."):
            lines.append((len(line) - len(line.lstrip(" ")), line.strip()))
    pos = 0

    def parse_block(indent):
        nonlocal pos
        if pos < len(lines) and lines[pos][1].startswith("- ") or (pos < len(lines) and lines[pos][1] == "-"):
            out = []
            while pos < len(lines) and lines[pos][0] == indent and (lines[pos][1].startswith("- ") or lines[pos][1] == "-"):
                item = lines[pos][1][1:].strip()
                pos += 1
                if not item:
                    out.append(parse_block(lines[pos][0]) if pos < len(lines) and lines[pos][0] > indent else None)
                elif re.match(r"^[^'\"\[{][^:]*:(\s|$)", item):
                    k, _, v = item.partition(":")
                    d = {k.strip(): _scalar(v) if v.strip() else None}
                    if pos < len(lines) and lines[pos][0] > indent:
                        sub = parse_block(lines[pos][0])
                        if isinstance(sub, dict) and not v.strip():
                            d[k.strip()] = sub
                        elif isinstance(sub, dict):
                            d.update(sub)
                    out.append(d)
                else:
                    out.append(_scalar(item))
            return out
        out = {}
        while pos < len(lines) and lines[pos][0] == indent:
            key, sep, value = lines[pos][1].partition(":")
            if not sep:
                raise ValueError(f"hydra.yaml: cannot parse line '{lines[pos][1]}'")
            pos += 1
            key = key.strip().strip("'\"")
            if value.strip():
                out[key] = _scalar(value)
            elif pos < len(lines) and (lines[pos][0] > indent or
                                       (lines[pos][0] == indent and lines[pos][1].startswith("-"))):
                out[key] = parse_block(lines[pos][0])
            else:
                out[key] = None
        return out

    if not lines:
        return {}
    result = parse_block(lines[0][0])
    if pos != len(lines):
        raise ValueError(f"hydra.yaml: cannot parse near line '{lines[pos][1]}' (unexpected indentation)")
    return result


def lookup(cfg, dotted):
    """cfg['a']['b'] for 'a.b', or None when any part is missing."""
    node = cfg
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _resolve(node, root, depth=0):
    if isinstance(node, dict):
        return {k: _resolve(v, root, depth) for k, v in node.items()}
    if isinstance(node, list):
        return [_resolve(v, root, depth) for v in node]
    if isinstance(node, str) and depth < 10:
        m = _INTERP.match(node.strip())
        if m:
            target = lookup(root, m.group(1))
            if target is not None:
                return _resolve(target, root, depth + 1)
    return node


def load_hydra(path, force_minimal=False):
    with open(path, "r", encoding="utf-8") as f:
        text = f.read()
    cfg = None
    if not force_minimal:
        try:
            import yaml  # python3-yaml
        except ImportError:
            yaml = None
        if yaml is not None:
            cfg = yaml.safe_load(text)
    if cfg is None and (force_minimal or text.strip()):
        cfg = parse_minimal_yaml(text)
    if cfg is None:
        cfg = {}
    if not isinstance(cfg, dict):
        raise ValueError(f"{path}: top level is not a mapping")
    return _resolve(cfg, cfg)
