"""The engine's outputs stay the same bit for bit across refactors of its code.

The digests below are golden values on purpose: they were computed with the engine as it stood
before ``engine/document.py`` was split into ``engine.core`` (commit 6385937), and this test's
only job is to show that a change meant to move or tidy the code leaves every result unchanged.
A change that is meant to change results (a new rule, a new ``ENGINE_VERSION``) updates them and
says so in its commit.

Each document is a small ``skimage.data`` image with the session of
:func:`tests.identity_support.events_for`; :func:`tests.identity_support.fingerprint` says what
is compared.
"""

from __future__ import annotations

import pytest

from tests.identity_support import fingerprint

DOCS = [
    # name, max side, first λ, digests
    (
        "coffee",
        128,
        0.3,
        {
            "base_id": "fc7982d3d5333f0bd20720ac5acbd6495a91858e5de904c553197f3426a61355",
            "states": "97ce1c40dbe8437e8a5127cc7e364be5418d8439",
            "final": "42192737bcd6c6bb512708ec1faff152af11c7cf7ff4d8f12a3048dab8ae7473",
            "diffs": "9df6efcf7538b3039b93b0286fe5230321eff24f",
            "reports": "84bfdb844e913f71dfd094802c95e1977bbeac29",
            "svg_middle": "012aeb34cb8e64abe218d631ecad0895902284da",
            "svg": "0019b48e038cd0c39b1470b7a38505175b733035",
            "svg_gradients": "84726d586175dc1049dbe06b273b66681b136d61",
            "svg_outline": "b0c699c3eed3216ed9b1a6d64ace916bc7c69820",
            "svg_ink": "a30782a0443029e031b1d5ce09a1691d0dd3b6fa",
            "strokes": "7cc21dd00f9245aaf1f34323027749e655294b2d",
            "snapshot": "b7ceb772af30e5413681be771f7d67615feb4fcc",
        },
    ),
    (
        "astronaut",
        128,
        0.45,
        {
            "base_id": "16a779f37a9b73d12308ddd3da5bb82ff1c6c9c2b67115e50e7ddf185425abc0",
            "states": "665b10bb83f99aabb7cb1c276028be4cc5530ae2",
            "final": "069aa7ad41aa8804e7705c55f119727fee05c1e630374aea5b9bdd9341041c65",
            "diffs": "ffccff8edb3e35bce6609169c41c9ffdaae024fb",
            "reports": "d8567a8f6246af5cda62dc6954b4505c4f1c58bf",
            "svg_middle": "b02929f417277079a8d6a917ee01411d26091ddb",
            "svg": "d8f36dfe53dc1ff82bfc1e92f6e6df529a43450b",
            "svg_gradients": "92ccba938683a53304c5ce4819d168827eb80777",
            "svg_outline": "cad8e7b3d1fc7c90d167846b61313590b03f14c1",
            "svg_ink": "190e827a9198db42f64ec71ce81889998613975b",
            "strokes": "883664e5cf3525472813470585d9f3ca3dbd563e",
            "snapshot": "546b8ef278e44ec90bbdf5b5a21c8478327e80a2",
        },
    ),
    (
        "camera",
        112,
        0.2,
        {
            "base_id": "79658d2709642290573ee1f0628095f716538017f0227a7a278098590d026d80",
            "states": "419e41cfa4335db679e7c6377621f37fdfcb1523",
            "final": "a358f1db04fa77c82dd6ccbe125844ad2a27834149812a95daf6856d0e79f01b",
            "diffs": "a1291bf4415bc2fc56d0560bf2d051b282e29653",
            "reports": "6b4f7e05d2184326d5c074a59226304631d9df76",
            "svg_middle": "b82b5fac8fdc1afeb06b2a33a47ab7bd8b20d60c",
            "svg": "c1dab70c795a5eb5ffbaca614d9cc80efae4c632",
            "svg_gradients": "d1beb525f1c09ff3e38230b2ebcd268e825c0e0a",
            "svg_outline": "38c3c506b21dda4abf1b3f6090b74daf19f49fcd",
            "svg_ink": "331ee085b43157867311fb83938c6e2c980a1066",
            "strokes": "29250b886b9207dff64f313a61c2ef70347229c8",
            "snapshot": "e192aa61df99e81b3d08abb1b38724f42a80c9e2",
        },
    ),
]


@pytest.mark.parametrize(("name", "max_side", "lam0", "expected"), DOCS, ids=[d[0] for d in DOCS])
def test_engine_outputs_are_unchanged(name, max_side, lam0, expected):
    assert fingerprint(name, max_side, lam0) == expected
