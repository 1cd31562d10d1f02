"""Loading checkpoints and DINO weights: torch.load with stand-ins for classes whose modules cannot be
imported, any supported checkpoint form flattened to 'component.name' -> tensor, and the ViT state_dict
found inside DINO / DINOv2 weights files."""

import re
import sys
import types

import st_io
from export_common import COMPONENTS, ExportError, warn


class _StubModules:
    """Stand-ins for Python modules a checkpoint's pickles name but that cannot be imported: each is a
    package whose every attribute is a generic nn.Module subclass. Unpickled objects of those classes keep
    their parameters, buffers and submodules, so state_dict() works. Removed from sys.modules afterwards.
    (torch 1.13's torch.load ignores its pickle_module argument, hence sys.modules rather than a custom
    Unpickler.)"""

    def __init__(self):
        import torch

        class _Stub(torch.nn.Module):
            def __init__(self, *args, **kwargs):  # reached when a pickle reconstructs by calling the class
                super().__init__()

            def __setstate__(self, state):
                if isinstance(state, dict):
                    torch.nn.Module.__setstate__(self, state)
                else:
                    torch.nn.Module.__init__(self)
                    self._stub_state = state

        self._base = _Stub
        self.names = []
        self.classes = set()

    def add(self, name):
        mod = types.ModuleType(name)
        mod.__path__ = []  # a package, so that 'models.vit' is looked up (and stubbed) in turn
        classes = {}

        def getattr_(attr, _mod=name):
            if attr.startswith("__"):
                raise AttributeError(attr)
            if attr not in classes:
                classes[attr] = type(attr, (self._base,), {"__module__": _mod})
                self.classes.add(f"{_mod}.{attr}")
            return classes[attr]

        mod.__getattr__ = getattr_
        sys.modules[name] = mod
        self.names.append(name)

    def remove(self):
        for n in self.names:
            sys.modules.pop(n, None)


def torch_load(path, what):
    """torch.load on CPU; when pickled classes' modules cannot be imported, retries with stand-ins."""
    import torch

    if path.endswith(".safetensors"):
        arrays, _ = st_io.load_file(path)
        return {k: torch.from_numpy(v) for k, v in arrays.items()}
    stubs, first_error = None, None
    try:
        for _ in range(64):
            try:
                obj = torch.load(path, map_location="cpu")
                break
            except ModuleNotFoundError as e:
                if not e.name or (stubs and e.name in stubs.names):
                    raise
                first_error = first_error or e
                stubs = stubs or _StubModules()
                stubs.add(e.name)
        else:
            raise ExportError([f"{what} {path}: too many missing modules ({first_error})"])
    except (ImportError, AttributeError) as e:
        raise ExportError([f"{what} {path}: cannot unpickle: {type(e).__name__}: {e}. Pass --code-path with "
                           f"the original code (the DINO-WM checkout) on it"])
    except ExportError:
        raise
    except Exception as e:  # noqa: BLE001
        raise ExportError([f"{what} {path}: cannot load: {type(e).__name__}: {e}"])
    finally:
        if stubs:
            stubs.remove()
    if stubs:
        warn(f"{what} {path}: {first_error}; loaded the objects of {', '.join(sorted(stubs.classes))} as "
             f"generic modules (parameters only). Pass --code-path DIR (the DINO-WM checkout) to unpickle "
             f"with the original classes.")
    return obj


def _is_tensor(x):
    import torch

    return isinstance(x, torch.Tensor)


def _is_module(x):
    import torch

    return isinstance(x, torch.nn.Module)


def _is_tensor_dict(x):
    return isinstance(x, dict) and len(x) > 0 and all(_is_tensor(v) for v in x.values())


def _module_hints(prefix, module, hints):
    """Reads architecture attributes that shapes cannot give (head counts, LayerNorm eps) from a module."""
    import torch

    for _, m in module.named_modules():
        if isinstance(m, torch.nn.LayerNorm):
            hints.setdefault(f"eps:{prefix}", float(m.eps))
        if hasattr(m, "to_qkv") and isinstance(getattr(m, "heads", None), int):
            hints.setdefault("predictor.heads", m.heads)
            scale = getattr(m, "scale", None)
            if isinstance(scale, float) and scale > 0:
                hints.setdefault("predictor.dim_head", int(round(scale ** -2)))
        if hasattr(m, "qkv") and isinstance(getattr(m, "num_heads", None), int):
            hints.setdefault("encoder.heads", m.num_heads)


def flatten_checkpoint(obj, hints, notes):
    """Any supported checkpoint form -> flat dict of 'component.name' -> tensor."""
    flat = {}
    if _is_module(obj):
        _module_hints("model", obj, hints)
        obj = obj.state_dict()
    if not isinstance(obj, dict):
        raise ExportError([f"checkpoint: expected a dict or a module, got {type(obj).__name__}"])
    if not any(c in obj for c in COMPONENTS) and not any(_is_tensor(v) for v in obj.values()):
        for wrapper in ("state_dict", "model", "world_model"):
            if isinstance(obj.get(wrapper), dict) or _is_module(obj.get(wrapper)):
                return flatten_checkpoint(obj[wrapper], hints, notes)
    for key, value in obj.items():
        if _is_tensor(value):
            flat[str(key)] = value
            continue
        comp = str(key)
        if comp in COMPONENTS:
            if _is_module(value):
                _module_hints(comp, value, hints)
                value = value.state_dict()
            if isinstance(value, dict):
                for k, v in value.items():
                    if _is_tensor(v):
                        flat[f"{comp}.{k}"] = v
                continue
            notes.append(f"checkpoint['{comp}'] is a {type(value).__name__}; ignored")
        elif _is_module(value) or _is_tensor_dict(value):
            notes.append(f"checkpoint['{comp}'] ignored (not one of {', '.join(COMPONENTS)})")
    # DataParallel / DDP wrappers.
    out = {}
    for k, v in flat.items():
        k = re.sub(r"(^|\.)module\.", r"\1", k)
        out[k] = v
    return out


def strip_backbone_prefix(sd):
    """Finds the ViT inside a state_dict (keys '<prefix>cls_token') and returns it without the prefix."""
    prefixes = sorted({k[: -len("cls_token")] for k in sd if k.endswith("cls_token")}, key=len)
    if not prefixes:
        return None
    prefix = prefixes[0]
    return {k[len(prefix):]: v for k, v in sd.items() if k.startswith(prefix)}


def load_dino_weights(path, hints):
    obj = torch_load(path, "DINO weights")
    if _is_module(obj):
        _module_hints("encoder", obj, hints)
        obj = obj.state_dict()
    if isinstance(obj, dict) and not _is_tensor_dict(obj):
        for key in ("teacher", "model", "state_dict", "student"):  # DINO training checkpoints: the teacher
            if isinstance(obj.get(key), dict):
                obj = obj[key]
                break
    if not isinstance(obj, dict):
        raise ExportError([f"DINO weights {path}: expected a state_dict, got {type(obj).__name__}"])
    sd = strip_backbone_prefix({str(k): v for k, v in obj.items() if _is_tensor(v)})
    if sd is None:
        raise ExportError([f"DINO weights {path}: no 'cls_token' tensor; not a DINO / DINOv2 ViT state_dict"])
    return sd


def flatten_block_chunks(sd):
    """DINOv2 'block chunks' (blocks.<chunk>.<i>.*) -> blocks.<i>.*"""
    out = {}
    for k, v in sd.items():
        m = re.match(r"^blocks\.\d+\.(\d+)\.(.*)$", k)
        out[f"blocks.{m.group(1)}.{m.group(2)}" if m else k] = v
    return out
