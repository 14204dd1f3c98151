//! iceoryx2 failures as readable errors: each names what was attempted (the node, the service,
//! the port, the message) and says in words what iceoryx2 reported ([`reason`]).

use std::fmt::Debug;

/// What an iceoryx2 operation of rulesim could not do.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum IpcError {
    /// The file prefix is not a valid iceoryx2 file name.
    #[error("'{prefix}' is not a valid iceoryx2 prefix (letters, digits, '_', '-', '.'): {reason}")]
    Prefix {
        /// The prefix.
        prefix: String,
        /// Why.
        reason: String,
    },
    /// An instance name that cannot name services.
    #[error("instance name '{0}' must be non-empty and contain no '/'")]
    Instance(String),
    /// A node or service name iceoryx2 refuses.
    #[error("'{name}' is not a valid iceoryx2 {what} name: {reason}")]
    Name {
        /// "node" or "service".
        what: &'static str,
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
    /// The node could not be created.
    #[error("cannot create the iceoryx2 node {name}: {reason}")]
    Node {
        /// The node name.
        name: String,
        /// Why.
        reason: String,
    },
    /// `create` of a service that exists (a live server of the instance holds it, or a dead
    /// one that is not cleaned up yet).
    #[error("the service {service} exists already")]
    ServiceExists {
        /// The service name.
        service: String,
    },
    /// A service could not be created or opened.
    #[error("cannot {access} the service {service}: {reason}")]
    Service {
        /// "create", "open" or "open or create".
        access: &'static str,
        /// The service name.
        service: String,
        /// Why.
        reason: String,
    },
    /// A port (server, client, notifier, listener) could not be created.
    #[error("cannot create the {port} of {service}: {reason}")]
    Port {
        /// "server", "client", "notifier" or "listener".
        port: &'static str,
        /// The service name.
        service: String,
        /// Why.
        reason: String,
    },
    /// A message could not be loaned or sent.
    #[error("cannot send the {what}: {reason}")]
    Send {
        /// The message, e.g. "session message".
        what: &'static str,
        /// Why.
        reason: String,
    },
    /// A message could not be received.
    #[error("cannot receive the {what}: {reason}")]
    Receive {
        /// The message, e.g. "action".
        what: &'static str,
        /// Why.
        reason: String,
    },
}

/// What an iceoryx2 error says, in words: the known failures in a sentence, any other by its
/// variant name split into words (`ExceedsMaxLoanSize` -> "exceeds max loan size").
pub fn reason(e: &impl Debug) -> String {
    let text = format!("{e:?}");
    // the innermost variant: `SendError(LoanError(ExceedsMaxLoanSize))` -> `ExceedsMaxLoanSize`
    let inner = text
        .split(|c: char| !c.is_ascii_alphanumeric())
        .rfind(|t| !t.is_empty())
        .unwrap_or(&text);
    let known = match inner {
        "DoesNotExist" => "it does not exist (is the server running?)",
        "AlreadyExists" => "it exists already",
        "InsufficientPermissions" => "insufficient permissions",
        "IsBeingCreatedByAnotherInstance" => "another process is creating it right now",
        "HangsInCreation" => "its creation hangs (a process died while creating it)",
        "ServiceInCorruptedState" => "its resources are missing or corrupted",
        "IncompatibleRequestOrResponseType" | "IncompatibleTypes" => {
            "it carries other message types (another wire schema version?)"
        }
        "IncompatibleMessagingPattern" => "it is of another messaging pattern",
        "ExceedsMaxSupportedServers" => "the service has its maximum number of servers already",
        "ExceedsMaxSupportedClients" => "the service has its maximum number of clients already",
        "ExceedsMaxSupportedNotifiers" => "the service has its maximum number of notifiers already",
        "ExceedsMaxSupportedListeners" => "the service has its maximum number of listeners already",
        "ExceedsMaxNumberOfNodes" => "the service has its maximum number of nodes already",
        "ExceedsMaxLoanSize" => "the message is larger than the port's largest loan",
        "ExceedsMaxLoans" => "too many messages are loaned at once",
        "ExceedsMaxActiveRequests" => "too many requests are in flight",
        "OutOfMemory" => "the port's shared memory is full",
        "ConnectionBrokenSinceSenderNoLongerExists" => "the other side is gone",
        "Interrupt" => "interrupted by a signal",
        _ => "",
    };
    if !known.is_empty() {
        return known.to_string();
    }
    if inner.starts_with("DoesNotSupportRequested") {
        return format!(
            "the existing service was created with lower limits ({}; another rulesim version?)",
            words(inner)
        );
    }
    words(inner)
}

/// `CamelCase` as lower-case words.
fn words(camel: &str) -> String {
    let mut s = String::with_capacity(camel.len() + 8);
    for (i, c) in camel.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                s.push(' ');
            }
            s.push(c.to_ascii_lowercase());
        } else {
            s.push(c);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    enum Loan {
        ExceedsMaxLoanSize,
        SomethingElseEntirely,
    }
    #[derive(Debug)]
    #[allow(dead_code)]
    enum Send {
        LoanError(Loan),
    }

    #[test]
    fn reasons_are_words() {
        assert_eq!(
            reason(&Send::LoanError(Loan::ExceedsMaxLoanSize)),
            "the message is larger than the port's largest loan"
        );
        assert_eq!(
            reason(&Loan::SomethingElseEntirely),
            "something else entirely"
        );
        let e = IpcError::Service {
            access: "open",
            service: "rulesim/a/session".into(),
            reason: reason(&"DoesNotExist"),
        };
        assert_eq!(
            e.to_string(),
            "cannot open the service rulesim/a/session: it does not exist (is the server running?)"
        );
    }
}
