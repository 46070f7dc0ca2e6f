"""Where inputs and outputs live: local paths or object-storage URLs, resolved in one place.

A *location* is a local path or a URL (``s3://bucket/key``, ``https://host/path``).
This module turns one into what each library needs:

- GDAL (rasterio): :func:`gdal_name` (``/vsis3/bucket/key``, ``/vsicurl/https://...``);
- obstore (small objects: catalogs, results tables, Zarr metadata): :func:`object_store`,
  :func:`read_bytes`, :func:`write_bytes`, :func:`list_keys`, :func:`delete`;
- zarr-python: :func:`zarr_store` (``zarr.storage.ObjectStore`` on obstore, or a
  ``LocalStore``).

Configuration comes only from the standard variables (and profiles), read once by
:func:`configure`: ``AWS_ENDPOINT_URL`` (or ``AWS_ENDPOINT_URL_S3``),
``AWS_ACCESS_KEY_ID`` / ``AWS_SECRET_ACCESS_KEY`` / ``AWS_SESSION_TOKEN``,
``AWS_REGION`` / ``AWS_DEFAULT_REGION``, ``AWS_PROFILE``, and GDAL's own
``AWS_S3_ENDPOINT``, ``AWS_HTTPS``, ``AWS_VIRTUAL_HOSTING``.  An ``AWS_ENDPOINT_URL``
is translated for GDAL (``AWS_S3_ENDPOINT`` = its host:port, ``AWS_HTTPS``,
``AWS_VIRTUAL_HOSTING=FALSE``) into this process's environment, so that GDAL here and
every Dask worker started from here (local processes inherit it; Slurm/PBS jobs get it
from the submitting environment, :func:`worker_environment`) read the same settings.

Secrets (the secret key, the session token and the access key id) never appear in
messages: every error raised here goes through :func:`redact`.
"""

from __future__ import annotations

import fnmatch
import functools
import logging
import os
import re
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

from ptrmgeo.errors import InputError, ParameterError

log = logging.getLogger(__name__)

#: URL schemes read and written through object storage
SCHEMES: tuple[str, ...] = ("s3", "http", "https")
#: environment variables holding secrets (their values are redacted from messages)
SECRET_VARIABLES: tuple[str, ...] = (
    "AWS_SECRET_ACCESS_KEY", "AWS_SESSION_TOKEN", "AWS_ACCESS_KEY_ID",
)
#: the standard variables that configure object storage (passed on to Dask workers)
AWS_VARIABLES: tuple[str, ...] = (
    "AWS_ENDPOINT_URL", "AWS_ENDPOINT_URL_S3", "AWS_REGION", "AWS_DEFAULT_REGION",
    "AWS_PROFILE", "AWS_S3_ENDPOINT", "AWS_HTTPS", "AWS_VIRTUAL_HOSTING",
    "AWS_SHARED_CREDENTIALS_FILE", "AWS_CONFIG_FILE", "AWS_NO_SIGN_REQUEST",
    "CPL_AWS_CREDENTIALS_FILE",
    *SECRET_VARIABLES,
)
_GLOB_CHARS = set("*?[")


# --------------------------------------------------------------------------- names


def is_url(location: Any) -> bool:
    """Whether ``location`` is an object-storage URL (``s3://``, ``http(s)://``).

    Examples
    --------
    >>> is_url("s3://bucket/dem.tif"), is_url("https://host/dem.tif"), is_url("dem.tif")
    (True, True, False)
    """
    return isinstance(location, str) and urlsplit(location).scheme.lower() in SCHEMES \
        and "://" in location


def join(location: str | os.PathLike, *parts: str) -> str:
    """``location`` / ``parts`` for a URL or a local path (no ``Path`` on URLs: it would
    turn ``s3://`` into ``s3:/``).

    Examples
    --------
    >>> join("s3://bucket/out.zarr", "zarr.json")
    's3://bucket/out.zarr/zarr.json'
    >>> join("s3://bucket/catalog.csv/..", "dem.tif")
    's3://bucket/dem.tif'
    """
    if not is_url(location):
        return str(Path(location, *parts))
    text = str(location).rstrip("/")
    for part in parts:
        text = f"{text}/{part.lstrip('/')}" if part else text
    scheme, _, rest = text.partition("://")
    out: list[str] = []
    for seg in rest.split("/"):
        if seg == "..":
            if len(out) > 1:
                out.pop()
        elif seg not in (".", ""):
            out.append(seg)
    return f"{scheme}://{'/'.join(out)}"


def parent(location: str | os.PathLike) -> str:
    """The folder (prefix) holding ``location``.

    Examples
    --------
    >>> parent("s3://bucket/cat/catalog.csv")
    's3://bucket/cat'
    """
    if not is_url(location):
        return str(Path(location).parent)
    return join(str(location), "..")


def name(location: str | os.PathLike) -> str:
    """The last part of ``location`` (file or object name)."""
    return str(location).rstrip("/").rsplit("/", 1)[-1] if is_url(location) \
        else Path(location).name


def suffix(location: str | os.PathLike) -> str:
    """The lower-case suffix of ``location`` (``.zarr``, ``.parquet``, ...).

    Examples
    --------
    >>> suffix("s3://bucket/run/scores.parquet"), suffix("map.ZARR/")
    ('.parquet', '.zarr')
    """
    base = name(location) if is_url(location) else Path(str(location).rstrip("/")).name
    dot = base.rfind(".")
    return base[dot:].lower() if dot > 0 else ""


def output_location(location: str | os.PathLike, suffixes: tuple[str, ...]) -> Path | str:
    """An output's location: a ``Path``, or a URL (kept as text), after checking its
    suffix. Zarr stores, CSV and Parquet tables go to object storage; a GeoTIFF does not
    (ParameterError saying so).

    Examples
    --------
    >>> output_location("s3://bucket/run/map.zarr", (".tif", ".zarr"))
    's3://bucket/run/map.zarr'
    """
    ext = suffix(location)
    if ext not in suffixes:
        raise ParameterError(f"{location}: the output must end in {' or '.join(suffixes)}")
    if not is_url(location):
        return Path(location)
    if not str(location).lower().startswith("s3://"):
        raise ParameterError(f"{location}: outputs go to local paths or s3:// URLs")
    if ext in (".tif", ".tiff"):
        raise ParameterError(f"{location}: GeoTIFF outputs are written to local paths only; "
                             "write a .zarr store to object storage")
    return str(location)


def resolve(base_folder: str | os.PathLike, ref: str) -> str:
    """``ref`` (a catalog's path column, a STAC href) relative to ``base_folder``,
    unless it is absolute or a URL."""
    if is_url(ref) or os.path.isabs(ref):
        return ref
    return join(base_folder, ref) if is_url(base_folder) else str(Path(base_folder) / ref)


def _split(url: str) -> tuple[str, str, str]:
    """(scheme, bucket or host, key) of a URL."""
    parts = urlsplit(url)
    return parts.scheme.lower(), parts.netloc, parts.path.lstrip("/")


def gdal_name(location: str | os.PathLike) -> str:
    """The name GDAL opens for ``location``: ``/vsis3/`` and ``/vsicurl/`` for URLs.

    Examples
    --------
    >>> gdal_name("s3://bucket/tiles/N42E001.hgt")
    '/vsis3/bucket/tiles/N42E001.hgt'
    >>> gdal_name("https://example.org/dem.tif")
    '/vsicurl/https://example.org/dem.tif'
    >>> gdal_name("local.tif")
    'local.tif'
    """
    if not is_url(location):
        return os.fspath(location)
    configure()
    scheme, bucket, key = _split(str(location))
    if scheme == "s3":
        return f"/vsis3/{bucket}/{key}"
    return f"/vsicurl/{location}"


# --------------------------------------------------------------------------- configuration


def _endpoint_url(env: dict[str, str]) -> str | None:
    """The S3 endpoint URL the standard variables name (AWS's or GDAL's spelling)."""
    url = env.get("AWS_ENDPOINT_URL_S3") or env.get("AWS_ENDPOINT_URL")
    if url:
        return url.rstrip("/")
    host = env.get("AWS_S3_ENDPOINT")
    if host:
        if "://" in host:
            return host.rstrip("/")
        https = env.get("AWS_HTTPS", "YES").upper() not in ("NO", "FALSE", "OFF", "0")
        return f"{'https' if https else 'http'}://{host.rstrip('/')}"
    return None


def gdal_settings(env: dict[str, str] | None = None) -> dict[str, str]:
    """GDAL's variables for the endpoint of the standard ``AWS_ENDPOINT_URL``.

    Only what GDAL lacks: variables the user set themselves are kept as they are.

    Examples
    --------
    >>> gdal_settings({"AWS_ENDPOINT_URL": "http://127.0.0.1:9000"})
    {'AWS_S3_ENDPOINT': '127.0.0.1:9000', 'AWS_HTTPS': 'NO', 'AWS_VIRTUAL_HOSTING': 'FALSE'}
    >>> gdal_settings({})
    {}
    """
    env = dict(os.environ if env is None else env)
    url = env.get("AWS_ENDPOINT_URL_S3") or env.get("AWS_ENDPOINT_URL")
    if not url:
        return _gdal_credentials_file(env)
    parts = urlsplit(url if "://" in url else f"https://{url}")
    wanted = {
        "AWS_S3_ENDPOINT": parts.netloc + parts.path.rstrip("/"),
        "AWS_HTTPS": "NO" if parts.scheme == "http" else "YES",
        "AWS_VIRTUAL_HOSTING": "FALSE",
    }
    return {**_gdal_credentials_file(env),
            **{k: v for k, v in wanted.items() if k not in env}}


def _gdal_credentials_file(env: dict[str, str]) -> dict[str, str]:
    """GDAL's name for the standard ``AWS_SHARED_CREDENTIALS_FILE`` (profiles' keys)."""
    path = env.get("AWS_SHARED_CREDENTIALS_FILE")
    if path and "CPL_AWS_CREDENTIALS_FILE" not in env:
        return {"CPL_AWS_CREDENTIALS_FILE": path}
    return {}


def configure() -> dict[str, str]:
    """Translate the standard variables for GDAL into this process's environment, once
    per setting (workers started from here inherit them). Returns what was set."""
    added = gdal_settings()
    if added:
        os.environ.update(added)
        log.debug("GDAL object-storage settings from AWS_ENDPOINT_URL: %s", added)
    return added


def worker_environment() -> dict[str, str]:
    """The object-storage variables of this process, for Dask workers started elsewhere.

    Local workers inherit the environment; batch jobs (dask-jobqueue) get it from the
    submitting environment (``sbatch`` and ``qsub -V`` export it): these are the
    variables that must be there. The secrets among them are never written to a job
    script by ptrmgeo (see :func:`job_script_lines`).
    """
    configure()
    return {k: os.environ[k] for k in AWS_VARIABLES if os.environ.get(k)}


def job_script_lines() -> list[str]:
    """``export`` lines of the non-secret object-storage settings, for a job script's
    prologue (the secrets reach jobs through the exported submitting environment)."""
    import shlex

    return [f"export {k}={shlex.quote(v)}" for k, v in worker_environment().items()
            if k not in SECRET_VARIABLES]


def redact(text: str) -> str:
    """``text`` with the values of the secret variables replaced by ``***``.

    Examples
    --------
    >>> import os
    >>> os.environ["AWS_SESSION_TOKEN"] = "tok-123"
    >>> redact("signed with tok-123")
    'signed with ***'
    >>> del os.environ["AWS_SESSION_TOKEN"]
    """
    for var in SECRET_VARIABLES:
        value = os.environ.get(var)
        if value and len(value) >= 4:
            text = text.replace(value, "***")
    return text


class RedactSecrets(logging.Filter):
    """A logging filter (for handlers) that replaces secret values in every record, the
    records of other libraries (botocore at DEBUG, GDAL) included."""

    def filter(self, record: logging.LogRecord) -> bool:
        text = record.getMessage()
        clean = redact(text)
        if clean != text:
            record.msg, record.args = clean, ()
        if record.exc_info and record.exc_info[1] is not None:
            exc = record.exc_info[1]
            if redact(str(exc)) != str(exc):  # keep the traceback out, with the secret
                record.msg = f"{clean} ({type(exc).__name__}: {redact(str(exc))})"
                record.args, record.exc_info, record.exc_text = (), None, None
        return True


def _region() -> str:
    return os.environ.get("AWS_REGION") or os.environ.get("AWS_DEFAULT_REGION") or "us-east-1"


def object_store(scheme: str, bucket: str, prefix: str = "") -> Any:
    """An obstore store for one bucket (``s3``, keys under ``prefix``) or host
    (``http(s)``), from the settings of :func:`configure` (cached per settings)."""
    settings = tuple((k, os.environ.get(k, "")) for k in AWS_VARIABLES)
    return _cached_store(scheme, bucket, prefix, settings)


@functools.lru_cache(maxsize=64)
def _cached_store(scheme: str, bucket: str, prefix: str,
                  settings: tuple[tuple[str, str], ...]) -> Any:
    from obstore.store import HTTPStore, S3Store

    if scheme == "s3":
        config: dict[str, Any] = {"region": _region()}
        endpoint = _endpoint_url(dict(os.environ))
        if endpoint:
            config["endpoint"] = endpoint
        if os.environ.get("AWS_VIRTUAL_HOSTING", "").upper() in ("TRUE", "YES", "ON"):
            config["virtual_hosted_style_request"] = True
        if os.environ.get("AWS_NO_SIGN_REQUEST", "").upper() in ("YES", "TRUE", "ON"):
            config["skip_signature"] = True
        client = {"allow_http": bool(endpoint and endpoint.startswith("http://"))}
        kwargs: dict[str, Any] = {}
        if os.environ.get("AWS_PROFILE") and not os.environ.get("AWS_ACCESS_KEY_ID"):
            import boto3
            from obstore.auth.boto3 import Boto3CredentialProvider

            kwargs["credential_provider"] = Boto3CredentialProvider(
                boto3.Session(profile_name=os.environ["AWS_PROFILE"]))
        return S3Store(bucket, prefix=prefix or None, config=config, client_options=client,
                       **kwargs)
    return HTTPStore.from_url(f"{scheme}://{bucket}",
                              client_options={"allow_http": scheme == "http"})


def _store_key(url: str) -> tuple[Any, str]:
    configure()
    scheme, bucket, key = _split(url)
    return object_store(scheme, bucket), key


# --------------------------------------------------------------------------- errors


_CODE = re.compile(r"<Code>([A-Za-z]+)</Code>")
_DENIED = ("InvalidAccessKeyId", "SignatureDoesNotMatch", "AccessDenied", "InvalidToken",
           "ExpiredToken", "InvalidClientTokenId", "AllAccessDisabled")


def storage_error(location: str, exc: BaseException | str, *, what: str = "object"
                  ) -> InputError:
    """One clear InputError for a failed object-storage request: which URL, and whether
    the bucket is missing, the object is missing, the credentials were rejected or the
    endpoint cannot be reached. Secrets are redacted; the server's XML is left out."""
    text = str(exc)
    codes = _CODE.findall(text)
    code = codes[0] if codes else ""
    _, bucket, _ = _split(location) if is_url(location) else ("", "", "")
    low = text.lower()
    if code == "NoSuchBucket" or "bucket does not exist" in low:
        problem = f"bucket {bucket!r} does not exist"
    elif code in _DENIED or "signature we calculated" in low or "access key id" in low:
        problem = (f"access denied: the credentials were rejected ({code or 'HTTP 403'}); "
                   "check AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY / AWS_SESSION_TOKEN "
                   "or AWS_PROFILE")
    elif code == "NoSuchKey" or isinstance(exc, FileNotFoundError) or "not found" in low \
            or "does not exist" in low or " 404" in low:
        problem = f"{what} not found"
    elif "permission" in low or " 403" in low or "forbidden" in low:
        problem = "access denied (HTTP 403)"
        if not is_url(location) or _split(location)[0] == "s3":
            problem += ("; check AWS_ACCESS_KEY_ID / AWS_SECRET_ACCESS_KEY / "
                        "AWS_SESSION_TOKEN or AWS_PROFILE")
    elif "credentials" in low and ("not defined" in low or "not filled" in low
                                   or "no credentials" in low or "not found" in low):
        problem = ("no credentials found; set AWS_ACCESS_KEY_ID and AWS_SECRET_ACCESS_KEY, "
                   "or AWS_PROFILE")
    elif "connect" in low or "dns" in low or "timed out" in low:
        endpoint = _endpoint_url(dict(os.environ)) or "the default AWS endpoint"
        problem = f"cannot reach the object store at {endpoint}"
    else:
        first = text.strip().splitlines()[0] if text.strip() else type(exc).__name__
        problem = f"object-storage request failed ({_CODE.sub('', first)[:200]})"
    return InputError(redact(f"{location}: {problem}"))


# --------------------------------------------------------------------------- objects


def access_problem(text: str) -> bool:
    """Whether an error's text (GDAL's, obstore's) is about reaching or signing for the
    store, not about the object's content."""
    low = text.lower()
    return any(w in low for w in ("credentials", "signature", "access denied", "accessdenied",
                                  "http response code: 403", "nosuchbucket",
                                  "could not resolve", "connection refused"))


def read_bytes(location: str | os.PathLike, *, what: str = "object") -> bytes:
    """The content of a local file or an object (InputError naming it if unreadable)."""
    if not is_url(location):
        try:
            return Path(location).read_bytes()
        except FileNotFoundError:
            raise InputError(f"{location}: {what} not found") from None
        except OSError as exc:
            raise InputError(f"{location}: cannot read {what} ({exc})") from None
    import obstore

    store, key = _store_key(str(location))
    try:
        return bytes(obstore.get(store, key).bytes())
    except Exception as exc:  # noqa: BLE001 - obstore's error types per cause
        raise storage_error(str(location), exc, what=what) from None


def write_bytes(location: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` whole: an object PUT (atomic on S3) or a local temp file + rename."""
    if not is_url(location):
        path = Path(location)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        return
    import obstore

    store, key = _store_key(str(location))
    try:
        obstore.put(store, key, data)
    except Exception as exc:  # noqa: BLE001
        raise storage_error(str(location), exc) from None


def head(location: str) -> dict[str, Any]:
    """``{"size": bytes, ...}`` of an object; InputError (one clear message) if it cannot
    be read: a ranged GET then tells a missing bucket from a missing object or rejected
    credentials (a HEAD answer has no body saying which)."""
    import obstore

    store, key = _store_key(location)
    try:
        return dict(obstore.head(store, key))
    except Exception as exc:  # noqa: BLE001
        first = exc
    try:
        obstore.get_range(store, key, start=0, length=1)
    except Exception as exc:  # noqa: BLE001
        raise storage_error(location, exc) from None
    raise storage_error(location, first) from None


def exists(location: str | os.PathLike) -> bool:
    """Whether the file or object exists (False for a missing object; InputError for a
    missing bucket or rejected credentials)."""
    if not is_url(location):
        return Path(location).exists()
    try:
        head(str(location))
    except InputError as exc:
        if str(exc).endswith("object not found"):
            return False
        raise
    return True


def list_keys(prefix_url: str) -> list[str]:
    """URLs of the objects under ``prefix_url`` (a folder-like prefix), sorted."""
    import obstore

    store, key = _store_key(prefix_url)
    prefix = key.rstrip("/") + "/" if key else ""
    scheme, bucket, _ = _split(prefix_url)
    try:
        names = [m["path"] for batch in obstore.list(store, prefix=prefix or None)
                 for m in batch]
    except Exception as exc:  # noqa: BLE001
        raise storage_error(prefix_url, exc, what="prefix") from None
    return sorted(f"{scheme}://{bucket}/{n}" for n in names)


def glob(pattern_url: str) -> list[str]:
    """URLs of the objects matching a glob (``*``, ``?``, ``[``) in an S3 URL."""
    head_part = re.split(r"[*?\[]", pattern_url, maxsplit=1)[0]
    prefix = head_part.rsplit("/", 1)[0]
    return [u for u in list_keys(prefix) if fnmatch.fnmatchcase(u, pattern_url)]


def has_glob(location: str) -> bool:
    """Whether a URL holds glob characters."""
    return bool(_GLOB_CHARS & set(location))


def delete(location: str) -> None:
    """Delete an object (missing is fine)."""
    import obstore

    store, key = _store_key(location)
    try:
        obstore.delete(store, key)
    except FileNotFoundError:
        pass
    except Exception as exc:  # noqa: BLE001
        raise storage_error(location, exc) from None


def delete_prefix(prefix_url: str) -> int:
    """Delete every object under ``prefix_url``; returns how many."""
    import obstore

    urls = list_keys(prefix_url)
    if not urls:
        return 0
    store, _ = _store_key(prefix_url)
    keys = [_split(u)[2] for u in urls]
    try:
        for k in range(0, len(keys), 1000):
            obstore.delete(store, keys[k:k + 1000])
    except Exception as exc:  # noqa: BLE001
        raise storage_error(prefix_url, exc) from None
    return len(keys)


def open_reader(location: str) -> Any:
    """A seekable binary file on an object (ranged reads), e.g. for ``zipfile``."""
    import obstore

    store, key = _store_key(location)
    try:
        return obstore.open_reader(store, key)
    except Exception as exc:  # noqa: BLE001
        raise storage_error(location, exc) from None


def zarr_store(location: str | os.PathLike, *, read_only: bool = False) -> Any:
    """A zarr-python store rooted at ``location`` (obstore for URLs, else a LocalStore)."""
    import zarr.storage

    if not is_url(location):
        return zarr.storage.LocalStore(str(location), read_only=read_only)
    configure()
    scheme, bucket, key = _split(str(location))
    if scheme != "s3":
        raise InputError(f"{location}: Zarr stores are written to s3:// URLs or local folders")
    return zarr.storage.ObjectStore(object_store(scheme, bucket, key.rstrip("/")),
                                    read_only=read_only)
