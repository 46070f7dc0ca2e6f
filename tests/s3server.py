"""A real S3 API on 127.0.0.1 for the tests: moto's server mode, with credentials checked.

:func:`start` launches ``python -m moto.server`` on a free port, creates an IAM user with
an access key allowed everything, and returns an :class:`S3Server` whose ``env`` holds
the standard variables (``AWS_ENDPOINT_URL``, the key, the secret, the region) a user
would set. Requests signed with any other key or secret are refused (moto checks
signatures once ``INITIAL_NO_AUTH_ACTION_COUNT`` requests have been made), so wrong
credentials are tested against a server, not assumed.

moto 5.2.1 miscomputes the signature of a listing whose ``prefix`` holds a ``/`` (boto3's
own ListObjectsV2 is refused as well), so ``start(check_credentials=False)`` gives a
server that accepts any key, for the tests that list prefixes; the credential tests use
a checking one.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: requests moto serves before it checks credentials: the three IAM calls of the setup
_SETUP_REQUESTS = 3


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class S3Server:
    """A running moto S3 server and the settings that reach it."""

    process: subprocess.Popen
    endpoint: str
    env: dict[str, str] = field(default_factory=dict)

    def client(self) -> Any:
        """A boto3 S3 client with the valid credentials (test set-up only)."""
        import boto3

        return boto3.client("s3", endpoint_url=self.endpoint, region_name="us-east-1",
                            aws_access_key_id=self.env["AWS_ACCESS_KEY_ID"],
                            aws_secret_access_key=self.env["AWS_SECRET_ACCESS_KEY"])

    def bucket(self, name: str) -> str:
        """Create bucket ``name`` (if new); returns ``s3://name``."""
        s3 = self.client()
        try:
            s3.create_bucket(Bucket=name)
        except s3.exceptions.BucketAlreadyOwnedByYou:
            pass
        return f"s3://{name}"

    def upload(self, path: str | Path, url: str) -> str:
        """Upload a local file to ``s3://bucket/key``; returns the URL."""
        bucket, _, key = url[len("s3://"):].partition("/")
        self.client().upload_file(str(path), bucket, key)
        return url

    def put(self, url: str, data: bytes) -> str:
        bucket, _, key = url[len("s3://"):].partition("/")
        self.client().put_object(Bucket=bucket, Key=key, Body=data)
        return url

    def keys(self, url: str) -> list[str]:
        """Keys under ``s3://bucket/prefix``."""
        bucket, _, prefix = url[len("s3://"):].partition("/")
        pages = self.client().get_paginator("list_objects_v2").paginate(
            Bucket=bucket, Prefix=prefix)
        return sorted(o["Key"] for p in pages for o in p.get("Contents", []))

    def stop(self) -> None:
        self.process.terminate()
        try:
            self.process.wait(10)
        except subprocess.TimeoutExpired:
            self.process.kill()


def start(*, check_credentials: bool = True) -> S3Server:
    """Start moto's server on a free local port and make a user; see the module doc."""
    import boto3

    port = _free_port()
    env = dict(os.environ)
    env.pop("INITIAL_NO_AUTH_ACTION_COUNT", None)
    if check_credentials:
        env["INITIAL_NO_AUTH_ACTION_COUNT"] = str(_SETUP_REQUESTS)
    proc = subprocess.Popen([sys.executable, "-m", "moto.server", "-H", "127.0.0.1",
                             "-p", str(port)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    endpoint = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            urllib.request.urlopen(f"{endpoint}/moto-api/", timeout=2).close()
            break
        except OSError:
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                raise RuntimeError("moto server did not start") from None
            time.sleep(0.1)
    iam = boto3.client("iam", endpoint_url=endpoint, region_name="us-east-1",
                       aws_access_key_id="setup", aws_secret_access_key="setup")
    iam.create_user(UserName="ptrmgeo")
    key = iam.create_access_key(UserName="ptrmgeo")["AccessKey"]
    iam.put_user_policy(UserName="ptrmgeo", PolicyName="all", PolicyDocument=json.dumps({
        "Version": "2012-10-17",
        "Statement": [{"Effect": "Allow", "Action": "*", "Resource": "*"}]}))
    return S3Server(proc, endpoint, {
        "AWS_ENDPOINT_URL": endpoint,
        "AWS_ACCESS_KEY_ID": key["AccessKeyId"],
        "AWS_SECRET_ACCESS_KEY": key["SecretAccessKey"],
        "AWS_REGION": "us-east-1",
    })


#: variables a test's environment must not inherit from the machine
CLEARED = ("AWS_ENDPOINT_URL", "AWS_ENDPOINT_URL_S3", "AWS_S3_ENDPOINT", "AWS_HTTPS",
           "AWS_VIRTUAL_HOSTING", "AWS_PROFILE", "AWS_SESSION_TOKEN", "AWS_DEFAULT_REGION",
           "AWS_ACCESS_KEY_ID", "AWS_SECRET_ACCESS_KEY", "AWS_REGION")
