"""Variants of gymnasium's MuJoCo models that differ from the originals in one named option.

``ant_with_integrator`` is gymnasium's ``Ant-v5`` with its model's ``<option integrator>`` changed:
``implicitfast`` takes one model evaluation a substep where the original ``RK4`` takes four. The
model file is written once from gymnasium's own ``ant.xml`` (to the temporary directory, named by
the integrator and a hash of the source, so a changed gymnasium asset gives a new file).
"""

import hashlib
import os
import re
import secrets
import tempfile

from gymnasium.envs.mujoco import ant_v5

from evoes.util import validation

INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")
ANT_XML = os.path.join(os.path.dirname(ant_v5.__file__), "assets", "ant.xml")
_OPTION = re.compile(r'(<option\b[^>]*\bintegrator=")([^"]+)(")')


def with_integrator(xml: str, integrator: str) -> str:
    """``xml`` with the integrator of its one ``<option>`` element replaced, nothing else."""
    integrator = validation.one_of("integrator", integrator, INTEGRATORS)
    changed, count = _OPTION.subn(lambda m: m.group(1) + integrator + m.group(3), xml)
    if count != 1:
        raise ValueError(f"expected one <option integrator=...> in the model, found {count}")
    return changed


def model_file(source: str, integrator: str) -> str:
    """The path of ``source`` with ``integrator``, written atomically if it is not there yet."""
    with open(source) as handle:
        xml = with_integrator(handle.read(), integrator)
    digest = hashlib.sha256(xml.encode()).hexdigest()[:12]
    name = f"evoes-{os.path.splitext(os.path.basename(source))[0]}-{integrator}-{digest}.xml"
    path = os.path.join(tempfile.gettempdir(), name)
    if not os.path.exists(path):
        partial = f"{path}.{secrets.token_hex(4)}.tmp"
        with open(partial, "w") as handle:
            handle.write(xml)
        os.replace(partial, path)
    return path


def ant_with_integrator(integrator: str = "implicitfast", **kwargs) -> ant_v5.AntEnv:
    """Gymnasium's ``AntEnv`` on its own model with ``integrator``; ``kwargs`` go to ``AntEnv``."""
    if "xml_file" in kwargs:
        raise ValueError("ant_with_integrator builds its model from gymnasium's ant.xml; pass no xml_file")
    return ant_v5.AntEnv(xml_file=model_file(ANT_XML, integrator), **kwargs)
