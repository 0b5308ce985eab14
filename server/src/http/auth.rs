//! Who is calling. With no team in the store the server runs single-team (everyone may
//! do everything; it only listens on loopback then). Once a team exists, every `/v1`
//! request needs `Authorization: Bearer <token>`, and a token reads or writes for its team.

use axum::extract::FromRequestParts;
use axum::http::header;
use axum::http::request::Parts;

use super::AppState;
use crate::error::AppError;
use crate::store::TokenAccess;

/// The caller of a request.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Caller {
    /// `None` in single-team mode.
    pub team: Option<String>,
    pub can_write: bool,
    /// An admin token: may also change items from before teams existed.
    pub admin: bool,
}

impl Caller {
    /// Refuses read-only tokens.
    pub fn require_write(&self) -> Result<(), AppError> {
        if self.can_write {
            Ok(())
        } else {
            Err(AppError::Forbidden("this token is read-only".into()))
        }
    }

    /// May this caller see something owned by `owner` (shared or not)?
    pub fn can_see(&self, owner: Option<&str>, shared: bool) -> bool {
        match (&self.team, owner) {
            (None, _) | (_, None) => true,
            (Some(me), Some(owner)) => shared || me == owner,
        }
    }

    /// The one check of every write to a library item (edit, revert, rename, tag,
    /// share): a writing token of the owning team. Items from before teams existed
    /// (`owner` = `None`) are read-only once teams exist.
    pub fn require_owner(&self, what: &str, id: &str, owner: Option<&str>) -> Result<(), AppError> {
        self.require_write()?;
        if self.can_change(owner) {
            Ok(())
        } else {
            Err(AppError::Forbidden(match owner {
                Some(_) => format!("{what} {id} belongs to another team"),
                None => format!(
                    "{what} {id} predates teams and is read-only (an admin token may change it)"
                ),
            }))
        }
    }

    /// May this caller change something owned by `owner`?
    pub fn can_change(&self, owner: Option<&str>) -> bool {
        match (&self.team, owner) {
            (None, _) => true,
            (Some(me), Some(owner)) => me == owner,
            // Items from before teams: an admin token's only.
            (Some(_), None) => self.admin,
        }
    }
}

impl FromRequestParts<AppState> for Caller {
    type Rejection = AppError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &AppState,
    ) -> Result<Self, Self::Rejection> {
        if !state.store.has_teams().await? {
            return Ok(Caller {
                team: None,
                can_write: true,
                admin: false,
            });
        }
        let header = parts
            .headers
            .get(header::AUTHORIZATION)
            .ok_or(AppError::AuthMissing)?;
        let token = header
            .to_str()
            .ok()
            .and_then(|v| v.strip_prefix("Bearer "))
            .map(str::trim)
            .filter(|t| !t.is_empty())
            .ok_or(AppError::AuthInvalid)?;
        let grant = state
            .store
            .token_grant(token)
            .await?
            .ok_or(AppError::AuthInvalid)?;
        Ok(Caller {
            team: Some(grant.team),
            can_write: grant.access.can_write(),
            admin: grant.access == TokenAccess::Admin,
        })
    }
}
