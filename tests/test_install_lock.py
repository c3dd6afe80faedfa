"""The environment is the one requirements.lock describes (issue 19): a drifted install is named
here, with the fix, instead of surfacing as a strange failure in some other test."""

from importlib import metadata
from pathlib import Path

from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

LOCK = Path(__file__).resolve().parents[1] / "requirements.lock"
FIX = "run `bash install.sh --test` (or refresh the lock: README, 'Installs')"


def read_lock(path: Path) -> dict[str, str]:
    """name -> exact version, from the lock's ``name==version`` lines."""
    pins = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, version = line.split("==")
            pins[canonicalize_name(name)] = version
    return pins


def drift(pins: dict[str, str]) -> list[str]:
    """What is installed differently from the lock (a local label such as +cpu is a build of the same release)."""
    problems = []
    for name, version in sorted(pins.items()):
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            problems.append(f"{name}: locked {version}, not installed")
            continue
        if Version(installed).public != Version(version).public:
            problems.append(f"{name}: locked {version}, installed {installed}")
    return problems


def requirement_closure(root: str, extras: set[str]) -> set[str]:
    """Every distribution that ``root[extras]`` needs, following the installed packages' metadata."""
    needed, todo = set(), [(root, frozenset(extras))]
    while todo:
        name, wanted = todo.pop()
        for text in metadata.requires(name) or []:
            req = Requirement(text)
            envs = [{**default_environment(), "extra": e} for e in (wanted or {""})]
            if req.marker and not any(req.marker.evaluate(env) for env in envs):
                continue
            key = canonicalize_name(req.name)
            if key not in needed:
                needed.add(key)
                todo.append((req.name, frozenset(req.extras)))
    return needed


def test_the_installed_versions_are_the_locked_ones():
    problems = drift(read_lock(LOCK))
    assert not problems, f"the environment differs from {LOCK.name}: {'; '.join(problems)}; {FIX}"


def test_the_lock_covers_everything_the_package_and_its_tests_need():
    missing = sorted(requirement_closure("dr-render", {"test"}) - set(read_lock(LOCK)))
    assert not missing, f"{LOCK.name} lacks {missing}: refresh it with `bash install.sh --refresh-lock`"


def test_a_drifted_environment_is_named(tmp_path):
    lock = tmp_path / "requirements.lock"
    numpy = metadata.version("numpy")
    lock.write_text(f"# comment\nnumpy=={numpy}\nscipy==0.1.0\nno-such-dist==1.0\n")
    assert drift(read_lock(lock)) == ["no-such-dist: locked 1.0, not installed",
                                      f"scipy: locked 0.1.0, installed {metadata.version('scipy')}"]
    assert drift({"torch": Version(metadata.version("torch")).public}) == []  # 2.13.0 matches 2.13.0+cpu
