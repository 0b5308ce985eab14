//! Request heads that hyper would refuse with a bare status line (a request line past
//! its 64 KiB URI limit, a head that overflows its read buffer, more than 100 header
//! fields, a request line or header that does not parse) are answered here instead,
//! with the problem+json body that every other error has. [`HeadGuard`] wraps a
//! connection's socket and follows its requests' framing (a head, then a
//! `Content-Length` or chunked body): it parses each head as its bytes arrive, *before*
//! hyper sees them, and when the head is one hyper would refuse it writes the problem
//! itself and ends the connection.
//!
//! **It only answers while no request of its connection is in flight**, so that its
//! reply never interleaves with one of hyper's. A connection whose framing it cannot
//! follow (another transfer coding, an upgrade, a pipelining client) is passed through
//! untouched from then on, and hyper answers as before.

use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::task::{Context, Poll, ready};

use axum::http::StatusCode;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};

/// The longest request head (request line and header fields) served, in bytes: below
/// hyper's URI limit (65,534 bytes) and its read buffer (408 KiB), so that this guard
/// answers before hyper would.
pub const MAX_HEAD_BYTES: usize = 64 * 1024;

/// Hyper's limit on header fields.
const MAX_HEADERS: usize = 100;

/// Where the connection's byte stream is.
#[derive(Debug)]
enum Framing {
    /// Within a head, or between requests: its bytes so far.
    Head(Vec<u8>),
    /// Within a body: the bytes left of it.
    Body(u64),
    /// Within a chunked body.
    Chunked(Chunk),
    /// Not followed any more.
    Opaque,
    /// Writing a refusal; then the connection ends.
    Replying { bytes: Vec<u8>, written: usize },
    /// The refusal is written: reads see the end of the stream.
    Done,
}

/// A socket whose request heads are checked before hyper parses them.
#[derive(Debug)]
pub struct HeadGuard<S> {
    inner: S,
    framing: Framing,
    /// The connection's requests in flight (see `serve::Tracked`).
    busy: Arc<AtomicUsize>,
}

impl<S> HeadGuard<S> {
    pub fn new(inner: S, busy: Arc<AtomicUsize>) -> HeadGuard<S> {
        HeadGuard {
            inner,
            framing: Framing::Head(Vec::new()),
            busy,
        }
    }

    /// Follows `fresh`, the bytes just read; a refusal when they complete a head that
    /// hyper would refuse (or make the head too long).
    fn follow(&mut self, mut fresh: &[u8]) -> Option<Refusal> {
        loop {
            match &mut self.framing {
                Framing::Body(left) => {
                    let n = (*left).min(fresh.len() as u64);
                    *left -= n;
                    fresh = &fresh[n as usize..];
                    if *left == 0 {
                        self.framing = Framing::Head(Vec::new());
                    }
                    if fresh.is_empty() {
                        return None;
                    }
                }
                Framing::Chunked(chunk) => match chunk.advance(&mut fresh) {
                    ChunkStep::More => return None,
                    ChunkStep::Ended => self.framing = Framing::Head(Vec::new()),
                    ChunkStep::Broken => {
                        self.framing = Framing::Opaque;
                        return None;
                    }
                },
                Framing::Head(head) => {
                    let ends_a_line = fresh.contains(&b'\n');
                    head.extend_from_slice(fresh);
                    // A head changes verdict only when a line ends (or it grows too
                    // long), so a client that sends a byte at a time costs one parse
                    // per line, not one per byte.
                    return if ends_a_line || head.len() > MAX_HEAD_BYTES {
                        self.parse_heads()
                    } else {
                        None
                    };
                }
                _ => return None,
            }
        }
    }

    /// Parses the heads buffered in `Framing::Head`, moving past each complete one and
    /// its body.
    fn parse_heads(&mut self) -> Option<Refusal> {
        let Framing::Head(buffer) = &mut self.framing else {
            return None;
        };
        let mut start = 0;
        let (verdict, next) = loop {
            let head = &buffer[start..];
            match parse_head(head) {
                Parsed::Partial if head.len() > MAX_HEAD_BYTES => {
                    break (Some(too_long(head)), None);
                }
                Parsed::Partial => break (None, None),
                Parsed::Refused(refusal) => break (Some(refusal), None),
                Parsed::Complete {
                    head_len,
                    body_len: BodyLength::Chunked,
                } => {
                    let mut rest = &head[head_len..];
                    let mut chunk = Chunk::Size(Vec::new());
                    match chunk.advance(&mut rest) {
                        ChunkStep::More => break (None, Some(Framing::Chunked(chunk))),
                        ChunkStep::Broken => break (None, Some(Framing::Opaque)),
                        // The next head starts where the body ended.
                        ChunkStep::Ended => start = buffer.len() - rest.len(),
                    }
                }
                Parsed::Complete {
                    body_len: BodyLength::Unknown,
                    ..
                } => break (None, Some(Framing::Opaque)),
                Parsed::Complete {
                    head_len,
                    body_len: BodyLength::Bytes(body_len),
                } => {
                    let after_head = (head.len() - head_len) as u64;
                    if after_head < body_len {
                        break (None, Some(Framing::Body(body_len - after_head)));
                    }
                    start += head_len + body_len as usize;
                }
            }
        };
        match next {
            Some(framing) => self.framing = framing,
            None => {
                buffer.drain(..start);
            }
        }
        verdict
    }

    /// Answers `refusal` when no request is in flight, else gives the connection up to
    /// hyper.
    fn refuse(&mut self, refusal: Refusal) -> bool {
        if self.busy.load(Ordering::SeqCst) > 0 {
            self.framing = Framing::Opaque;
            return false;
        }
        tracing::info!(status = refusal.status.as_u16(), detail = %refusal.detail, "refusing a request head");
        self.framing = Framing::Replying {
            bytes: refusal.to_http(),
            written: 0,
        };
        true
    }
}

impl<S: AsyncWrite + Unpin> HeadGuard<S> {
    /// Writes the refusal; `Ready` once it is all written and flushed.
    fn poll_reply(&mut self, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        while let Framing::Replying { bytes, written } = &mut self.framing {
            if *written < bytes.len() {
                let n = ready!(Pin::new(&mut self.inner).poll_write(cx, &bytes[*written..]))?;
                if n == 0 {
                    return Poll::Ready(Err(io::ErrorKind::WriteZero.into()));
                }
                *written += n;
            } else {
                ready!(Pin::new(&mut self.inner).poll_flush(cx))?;
                self.framing = Framing::Done;
            }
        }
        Poll::Ready(Ok(()))
    }
}

impl<S: AsyncRead + AsyncWrite + Unpin> AsyncRead for HeadGuard<S> {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let this = self.get_mut();
        match this.framing {
            // After a refusal the reader sees the end of the stream: hyper closes the
            // connection without an answer of its own.
            Framing::Replying { .. } | Framing::Done => return this.poll_reply(cx),
            Framing::Opaque => return Pin::new(&mut this.inner).poll_read(cx, buf),
            Framing::Head(_) | Framing::Body(_) | Framing::Chunked(_) => {}
        }
        let before = buf.filled().len();
        ready!(Pin::new(&mut this.inner).poll_read(cx, buf))?;
        if let Some(refusal) = this.follow(&buf.filled()[before..])
            && this.refuse(refusal)
        {
            // Hyper never sees the refused bytes.
            buf.set_filled(before);
            return this.poll_reply(cx);
        }
        Poll::Ready(Ok(()))
    }
}

impl<S: AsyncWrite + Unpin> AsyncWrite for HeadGuard<S> {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        data: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.get_mut().inner).poll_write(cx, data)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.get_mut().inner).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.inner.is_write_vectored()
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().inner).poll_shutdown(cx)
    }
}

/// What a head's bytes so far are.
#[derive(Debug)]
enum Parsed {
    Partial,
    /// A whole head of `head_len` bytes, and how its body is framed.
    Complete {
        head_len: usize,
        body_len: BodyLength,
    },
    Refused(Refusal),
}

fn parse_head(bytes: &[u8]) -> Parsed {
    let mut headers = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut request = httparse::Request::new(&mut headers);
    match request.parse(bytes) {
        Ok(httparse::Status::Partial) => Parsed::Partial,
        Ok(httparse::Status::Complete(head_len)) if head_len > MAX_HEAD_BYTES => {
            Parsed::Refused(too_long(bytes))
        }
        Ok(httparse::Status::Complete(head_len)) => {
            // Hyper parses the target as a URI and refuses what `http` does not accept,
            // which httparse lets through. `http` accepts raw bytes past ASCII (UTF-8)
            // in a path, which RFC 3986 does not: they are refused here too, rather
            // than routed to a 404.
            let target = bytes
                .split(|&b| b == b'\n')
                .find(|line| !line.iter().all(u8::is_ascii_whitespace))
                .and_then(|line| line.split(|&b| b == b' ').nth(1))
                .unwrap_or_default();
            if target.iter().any(|b| !(0x21..=0x7e).contains(b))
                || axum::http::Uri::try_from(target).is_err()
            {
                return Parsed::Refused(Refusal {
                    status: StatusCode::BAD_REQUEST,
                    detail: format!(
                        "the request target {:?} is not a valid URI (percent-encode bytes that are not ASCII)",
                        String::from_utf8_lossy(&target[..target.len().min(200)])
                    ),
                });
            }
            match body_length(request.headers) {
                Ok(body_len) => Parsed::Complete { head_len, body_len },
                Err(refusal) => Parsed::Refused(refusal),
            }
        }
        Err(httparse::Error::TooManyHeaders) => Parsed::Refused(Refusal {
            status: StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE,
            detail: format!("the request has more than {MAX_HEADERS} header fields"),
        }),
        Err(e) => Parsed::Refused(Refusal {
            status: StatusCode::BAD_REQUEST,
            detail: format!("the request head does not parse: {e}"),
        }),
    }
}

/// How a request's body is framed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BodyLength {
    /// `Content-Length` bytes (0 without one).
    Bytes(u64),
    /// `Transfer-Encoding: chunked`.
    Chunked,
    /// Another transfer coding, or an upgrade: not followed.
    Unknown,
}

/// The framing of a request's body from its header fields; a refusal for a
/// `Content-Length` that is not one plain decimal number, as hyper refuses it.
fn body_length(headers: &[httparse::Header<'_>]) -> Result<BodyLength, Refusal> {
    let mut length = None;
    let mut coding = None;
    for h in headers {
        let name = h.name;
        if name.eq_ignore_ascii_case("upgrade") {
            return Ok(BodyLength::Unknown);
        }
        if name.eq_ignore_ascii_case("transfer-encoding") {
            // The last coding decides (RFC 9112 §6.3); hyper checks the rest.
            let last = h.value.rsplit(|&b| b == b',').next().unwrap_or_default();
            coding = Some(if last.trim_ascii().eq_ignore_ascii_case(b"chunked") {
                BodyLength::Chunked
            } else {
                BodyLength::Unknown
            });
        }
        if name.eq_ignore_ascii_case("content-length") {
            let text = std::str::from_utf8(h.value).unwrap_or_default().trim();
            let value = text
                .bytes()
                .all(|b| b.is_ascii_digit())
                .then(|| text.parse::<u64>().ok())
                .flatten()
                .filter(|v| length.is_none_or(|l| l == *v))
                .ok_or_else(|| Refusal {
                    status: StatusCode::BAD_REQUEST,
                    detail: format!(
                        "Content-Length {:?} is not one decimal number of bytes",
                        String::from_utf8_lossy(&h.value[..h.value.len().min(40)])
                    ),
                })?;
            length = Some(value);
        }
    }
    Ok(match (coding, length) {
        (Some(coding), None) => coding,
        // Both: hyper decides (it refuses the pair).
        (Some(_), Some(_)) => BodyLength::Unknown,
        (None, length) => BodyLength::Bytes(length.unwrap_or(0)),
    })
}

/// Where a chunked body is (RFC 9112 §7.1): `size[;ext] CRLF data CRLF` … `0 CRLF`,
/// trailer fields, `CRLF`.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Chunk {
    /// The size line so far.
    Size(Vec<u8>),
    /// Data bytes left of the chunk.
    Data(u64),
    /// The CRLF after a chunk's data: bytes left of it.
    DataEnd(u8),
    /// Trailer lines: bytes of the current one (CR excluded).
    Trailer(usize),
}

#[derive(Debug, PartialEq, Eq)]
enum ChunkStep {
    /// The bytes are used up within the body.
    More,
    /// The body ended; the bytes left are the next head's.
    Ended,
    /// Not a chunked body this guard can follow.
    Broken,
}

/// The longest chunk-size line followed (a size and its extensions).
const MAX_CHUNK_LINE: usize = 4096;

impl Chunk {
    /// Moves through `bytes`, leaving in it what comes after the body.
    fn advance(&mut self, bytes: &mut &[u8]) -> ChunkStep {
        while let Some((&b, rest)) = bytes.split_first() {
            match self {
                Chunk::Data(left) => {
                    let n = (*left).min(bytes.len() as u64);
                    *left -= n;
                    *bytes = &bytes[n as usize..];
                    if *left == 0 {
                        *self = Chunk::DataEnd(2);
                    }
                    continue;
                }
                Chunk::Size(line) if b == b'\n' => {
                    let text = String::from_utf8_lossy(line);
                    let digits = text.split(';').next().unwrap_or_default().trim();
                    let Ok(size) = u64::from_str_radix(digits, 16) else {
                        return ChunkStep::Broken;
                    };
                    *self = if size == 0 {
                        Chunk::Trailer(0)
                    } else {
                        Chunk::Data(size)
                    };
                }
                Chunk::Size(line) if line.len() >= MAX_CHUNK_LINE => return ChunkStep::Broken,
                Chunk::Size(line) => line.push(b),
                Chunk::DataEnd(left) => {
                    let expected = if *left == 2 { b'\r' } else { b'\n' };
                    if b != expected {
                        return ChunkStep::Broken;
                    }
                    *left -= 1;
                    if *left == 0 {
                        *self = Chunk::Size(Vec::new());
                    }
                }
                Chunk::Trailer(0) if b == b'\n' => {
                    *bytes = rest;
                    return ChunkStep::Ended;
                }
                Chunk::Trailer(len) if b == b'\n' => *len = 0,
                Chunk::Trailer(_) if b == b'\r' => {}
                Chunk::Trailer(len) => *len += 1,
            }
            *bytes = rest;
        }
        ChunkStep::More
    }
}

/// A head over [`MAX_HEAD_BYTES`]: 414 while its request line has not ended, else 431.
fn too_long(head: &[u8]) -> Refusal {
    match head.iter().position(|&b| b == b'\n') {
        Some(line) if line <= MAX_HEAD_BYTES => Refusal {
            status: StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE,
            detail: format!(
                "the request head is over {MAX_HEAD_BYTES} bytes (its header fields are too long)"
            ),
        },
        _ => Refusal {
            status: StatusCode::URI_TOO_LONG,
            detail: format!(
                "the request line is over {MAX_HEAD_BYTES} bytes; a request target of at most {} bytes is served",
                crate::http::MAX_URI_BYTES
            ),
        },
    }
}

/// An answer to a head that is not served.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Refusal {
    status: StatusCode,
    detail: String,
}

impl Refusal {
    /// The whole HTTP/1.1 response: the problem+json body every error has, and the end
    /// of the connection.
    fn to_http(&self) -> Vec<u8> {
        let problem = crate::http::problem_for_status(self.status, self.detail.clone());
        let body = serde_json::to_vec(&problem).unwrap_or_default();
        let mut out = format!(
            "HTTP/1.1 {} {}\r\ncontent-type: {}\r\ncontent-length: {}\r\nconnection: close\r\n\r\n",
            self.status.as_u16(),
            self.status.canonical_reason().unwrap_or("Error"),
            proto::problem::PROBLEM_CONTENT_TYPE,
            body.len()
        )
        .into_bytes();
        out.extend_from_slice(&body);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guard() -> HeadGuard<()> {
        HeadGuard::new((), Arc::new(AtomicUsize::new(0)))
    }

    /// Heads followed across reads and bodies: a request with a body, then the next
    /// head split over two reads, then a chunked one that ends the following.
    #[test]
    fn framing_follows_heads_and_content_length_bodies() {
        let mut g = guard();
        assert_eq!(
            g.follow(b"POST /v1/fits HTTP/1.1\r\nContent-Length: 5\r\n\r\nab"),
            None
        );
        assert!(matches!(g.framing, Framing::Body(3)), "{:?}", g.framing);
        assert_eq!(g.follow(b"cdeGET /hea"), None);
        assert!(matches!(&g.framing, Framing::Head(h) if h == b"GET /hea"));
        assert_eq!(g.follow(b"lthz HTTP/1.1\r\nHost: x\r\n\r\n"), None);
        assert!(matches!(&g.framing, Framing::Head(h) if h.is_empty()));
        assert_eq!(
            g.follow(b"POST /x HTTP/1.1\r\nTransfer-Encoding: gzip\r\n\r\n5\r\n"),
            None
        );
        assert!(matches!(g.framing, Framing::Opaque));
        // Nothing is refused once the stream is opaque.
        assert_eq!(g.follow(&[b'x'; 2 * MAX_HEAD_BYTES]), None);
    }

    /// Chunked bodies are followed to their end, extensions and trailers included,
    /// whichever way the reads split them; a broken one makes the stream opaque.
    #[test]
    fn chunked_bodies_are_followed_across_reads() {
        let stream: &[u8] = b"POST /v1/measurements HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n\
            5;ext=1\r\nhello\r\n10\r\n0123456789abcdef\r\n0\r\nx-trailer: 1\r\n\r\nGET /next";
        for split in [1, 2, 3, 7, 64, stream.len()] {
            let mut g = guard();
            for piece in stream.chunks(split) {
                assert_eq!(g.follow(piece), None, "split {split}");
            }
            assert!(
                matches!(&g.framing, Framing::Head(h) if h == b"GET /next"),
                "split {split}: {:?}",
                g.framing
            );
        }
        let mut g = guard();
        assert_eq!(
            g.follow(b"POST / HTTP/1.1\r\ntransfer-encoding: chunked\r\n\r\nzz\r\n"),
            None
        );
        assert!(matches!(g.framing, Framing::Opaque));
    }

    /// Two pipelined requests in one read are both followed.
    #[test]
    fn pipelined_heads_in_one_read_are_followed() {
        let mut g = guard();
        let two = b"GET /a HTTP/1.1\r\n\r\nPOST /b HTTP/1.1\r\ncontent-length: 2\r\n\r\nxyGET /c";
        assert_eq!(g.follow(two), None);
        assert!(matches!(&g.framing, Framing::Head(h) if h == b"GET /c"));
    }

    /// What hyper answers with a bare status line is refused here, with the right
    /// status: a long request line (414), long header fields or too many (431), and a
    /// head that does not parse (400).
    #[test]
    fn heads_hyper_would_refuse_are_refused_with_a_reason() {
        let status = |bytes: &[u8]| guard().follow(bytes).map(|r| r.status);
        let mut long_line = b"GET /v1/materials?q=".to_vec();
        long_line.extend(std::iter::repeat_n(b'x', 70_000));
        assert_eq!(status(&long_line), Some(StatusCode::URI_TOO_LONG));
        let mut complete = long_line.clone();
        complete.extend_from_slice(b" HTTP/1.1\r\n\r\n");
        assert_eq!(status(&complete), Some(StatusCode::URI_TOO_LONG));
        let mut long_header = b"GET / HTTP/1.1\r\nx-big: ".to_vec();
        long_header.extend(std::iter::repeat_n(b'y', 70_000));
        assert_eq!(
            status(&long_header),
            Some(StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE)
        );
        let mut many = b"GET / HTTP/1.1\r\n".to_vec();
        for k in 0..101 {
            many.extend_from_slice(format!("x-{k}: 1\r\n").as_bytes());
        }
        many.extend_from_slice(b"\r\n");
        assert_eq!(
            status(&many),
            Some(StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE)
        );
        for bad in [
            &b"GET /\xff\xfe HTTP/1.1\r\n\r\n"[..],
            b"G\x01T / HTTP/1.1\r\n\r\n",
            b"POST / HTTP/1.1\r\nContent-Length: 12x\r\n\r\n",
            b"POST / HTTP/1.1\r\nContent-Length: 1\r\nContent-Length: 2\r\n\r\n",
        ] {
            assert_eq!(
                status(bad),
                Some(StatusCode::BAD_REQUEST),
                "{}",
                String::from_utf8_lossy(bad)
            );
        }
        // A head near the limit is served.
        let mut fine = b"GET /?q=".to_vec();
        fine.extend(std::iter::repeat_n(b'z', 60_000));
        fine.extend_from_slice(b" HTTP/1.1\r\nHost: x\r\n\r\n");
        assert_eq!(status(&fine), None);
    }

    /// The refusal is a whole HTTP response with a problem+json body that says why.
    #[test]
    fn a_refusal_is_a_problem_json_response_that_closes() {
        let refusal = Refusal {
            status: StatusCode::URI_TOO_LONG,
            detail: "too long".into(),
        };
        let http = String::from_utf8(refusal.to_http()).expect("utf-8");
        let (head, body) = http.split_once("\r\n\r\n").expect("head and body");
        assert!(head.starts_with("HTTP/1.1 414 URI Too Long\r\n"), "{head}");
        assert!(head.contains("content-type: application/problem+json"));
        assert!(head.contains("connection: close"));
        assert!(head.contains(&format!("content-length: {}", body.len())));
        let problem: proto::Problem = serde_json::from_str(body).expect("problem");
        assert_eq!(
            (
                problem.code.as_str(),
                problem.status,
                problem.detail.as_str()
            ),
            ("http.414", 414, "too long")
        );
    }

    /// While a request is in flight the guard does not answer: it gives the connection
    /// up to hyper rather than write between hyper's bytes.
    #[test]
    fn no_refusal_is_written_while_a_request_is_in_flight() {
        let busy = Arc::new(AtomicUsize::new(1));
        let mut g = HeadGuard::new((), Arc::clone(&busy));
        let refusal = g.follow(b"BAD\x01 / HTTP/1.1\r\n\r\n").expect("a bad head");
        assert!(!g.refuse(refusal.clone()));
        assert!(matches!(g.framing, Framing::Opaque));
        busy.store(0, Ordering::SeqCst);
        let mut idle = HeadGuard::new((), busy);
        assert!(idle.refuse(refusal));
        assert!(matches!(idle.framing, Framing::Replying { .. }));
    }
}
