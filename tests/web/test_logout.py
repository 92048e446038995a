"""Logging out in real Chromium against the real hub: the page's "Log out" revokes its
token at the hub, so a copy of it (another tab, a shoulder-surfed URL, a shared PC's
history) is refused from then on, and the tab itself forgets it."""

from __future__ import annotations

import httpx
import pytest

from .live_pages import make_user, stored_auth
from .test_browser import login, new_page

pytestmark = pytest.mark.browser

TUTOR = "qa-logout-tutor"


def test_log_out_revokes_the_token_at_the_hub(lab, browser):
    make_user(lab, TUTOR, role="tutor")
    page = new_page(browser, errors := [])
    try:
        login(page, lab.base_url, TUTOR)
        page.wait_for_url("**/tutor.html*")
        token = stored_auth(page)["token"]
        bearer = {"Authorization": f"Bearer {token}"}
        assert httpx.get(f"{lab.base_url}/api/users/me", headers=bearer).status_code == 200

        page.click("#logout")
        page.wait_for_url("**/index.html*")
        assert page.evaluate("sessionStorage.getItem('fillsim.auth')") is None
        assert httpx.get(f"{lab.base_url}/api/users/me", headers=bearer).status_code == 401
    finally:
        page.close()
    assert not [e for e in errors if "401" not in e], errors
