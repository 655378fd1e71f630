//! `human-expert --web`: the states to label on a local web page, each with its picture and a
//! button per action (a text field for a box), served over plain HTTP by a thread of its own.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, Sender, channel};
use std::sync::{Arc, Mutex};

use anyhow::Context;
use il_core::{Action, Space};

use super::{Asked, Person, Task, choices, parse_answer};

/// The largest request the page reads (its forms send a few bytes).
const MAX_REQUEST: usize = 64 * 1024;

/// A state waiting on the page.
struct Waiting {
    n: usize,
    picture: Option<PathBuf>,
    values: Vec<f32>,
    /// Why the last answer to it was refused.
    refused: Option<String>,
}

/// What the page shows, shared with the server thread.
struct Shown {
    waiting: Vec<Waiting>,
    space: Space,
    names: Option<&'static [&'static str]>,
    env: String,
}

/// The page: its server thread runs for the life of the process.
pub(super) struct Page {
    shown: Arc<Mutex<Shown>>,
    answers: Receiver<(usize, Action)>,
}

impl Page {
    /// Starts serving `task`'s states at `address` and writes the page's address to `prompts`
    /// (if it opens) and to stderr.
    pub(super) fn serve(address: &str, prompts: &Path, task: &Task) -> anyhow::Result<Page> {
        let listener = TcpListener::bind(address).with_context(|| format!("--web {address}: cannot listen there"))?;
        let url = format!("http://{}/", listener.local_addr()?);
        let line = format!("human-expert: the states to label are at {url}\n");
        eprint!("{line}");
        if let Ok(mut f) = std::fs::OpenOptions::new().append(true).open(prompts) {
            // Best effort: the address is on stderr too.
            let _ = f.write_all(line.as_bytes());
        }
        let shown = Arc::new(Mutex::new(Shown {
            waiting: Vec::new(),
            space: task.space.clone(),
            names: task.names,
            env: task.env.clone(),
        }));
        let (tx, answers) = channel();
        let served = shown.clone();
        std::thread::spawn(move || {
            for stream in listener.incoming().flatten() {
                // A broken connection concerns that request only.
                let _ = respond(stream, &served, &tx);
            }
        });
        Ok(Page { shown, answers })
    }
}

impl Person for Page {
    fn answer(
        &mut self,
        _task: &Task,
        asked: &[Asked],
        answered: &mut dyn FnMut(usize, Action) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        {
            let mut shown = lock(&self.shown);
            shown.waiting = asked
                .iter()
                .map(|a| Waiting {
                    n: a.n,
                    picture: a.picture.clone(),
                    values: a.values.clone(),
                    refused: None,
                })
                .collect();
        }
        let mut left = asked.len();
        while left > 0 {
            let (n, action) = self.answers.recv().context("the web page's server stopped")?;
            if let Some(k) = asked.iter().position(|a| a.n == n) {
                answered(k, action)?;
                left -= 1;
            }
        }
        Ok(())
    }
}

fn lock(shown: &Mutex<Shown>) -> std::sync::MutexGuard<'_, Shown> {
    shown.lock().unwrap_or_else(|p| p.into_inner())
}

/// Answers one request: `GET /` (the page), `GET /picture/N` (a state's picture), `POST /answer`
/// (`n=N&action=...`, then back to the page).
fn respond(mut stream: TcpStream, shown: &Mutex<Shown>, answers: &Sender<(usize, Action)>) -> std::io::Result<()> {
    let mut reader = BufReader::new(stream.try_clone()?);
    let mut request_line = String::new();
    reader.read_line(&mut request_line)?;
    let mut length = 0usize;
    let mut header_bytes = 0;
    loop {
        let mut header = String::new();
        if reader.read_line(&mut header)? == 0 || header == "\r\n" || header == "\n" {
            break;
        }
        header_bytes += header.len();
        if header_bytes > MAX_REQUEST {
            return send(&mut stream, "413 Payload Too Large", "text/plain", b"request too large");
        }
        if let Some((name, value)) = header.split_once(':')
            && name.eq_ignore_ascii_case("content-length")
        {
            length = value.trim().parse().unwrap_or(0);
        }
    }
    let mut parts = request_line.split_whitespace();
    let (method, path) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    match (method, path) {
        ("GET", "/") => {
            let page = page(&lock(shown));
            send(&mut stream, "200 OK", "text/html; charset=utf-8", page.as_bytes())
        }
        ("GET", p) if p.starts_with("/picture/") => {
            let n = p["/picture/".len()..].parse::<usize>().ok();
            let file = {
                let shown = lock(shown);
                shown
                    .waiting
                    .iter()
                    .find(|w| Some(w.n) == n)
                    .and_then(|w| w.picture.clone())
            };
            match file.and_then(|f| std::fs::read(f).ok()) {
                Some(png) => send(&mut stream, "200 OK", "image/png", &png),
                None => send(&mut stream, "404 Not Found", "text/plain", b"no such picture"),
            }
        }
        ("POST", "/answer") if length <= MAX_REQUEST => {
            let mut body = vec![0u8; length];
            reader.read_exact(&mut body)?;
            let form = form_fields(&String::from_utf8_lossy(&body));
            let n = form
                .iter()
                .find(|(k, _)| k == "n")
                .and_then(|(_, v)| v.parse::<usize>().ok());
            let text = form.iter().find(|(k, _)| k == "action").map_or("", |(_, v)| v.as_str());
            let mut shown = lock(shown);
            if let Some(n) = n
                && let Some(k) = shown.waiting.iter().position(|w| w.n == n)
            {
                match parse_answer(text, &shown.space, shown.names) {
                    Ok(action) => {
                        shown.waiting.remove(k);
                        // The receiver lives as long as the process.
                        let _ = answers.send((n, action));
                    }
                    Err(why) => shown.waiting[k].refused = Some(why),
                }
            }
            drop(shown);
            let head = "HTTP/1.1 303 See Other\r\nLocation: /\r\nContent-Length: 0\r\nConnection: close\r\n\r\n";
            stream.write_all(head.as_bytes())
        }
        _ => send(
            &mut stream,
            "404 Not Found",
            "text/plain",
            b"not here: GET / is the page",
        ),
    }
}

fn send(stream: &mut TcpStream, status: &str, kind: &str, body: &[u8]) -> std::io::Result<()> {
    let head = format!(
        "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n",
        body.len()
    );
    stream.write_all(head.as_bytes())?;
    stream.write_all(body)?;
    stream.flush()
}

/// The fields of an `application/x-www-form-urlencoded` body.
fn form_fields(body: &str) -> Vec<(String, String)> {
    body.split('&')
        .filter_map(|pair| pair.split_once('='))
        .map(|(k, v)| (url_decode(k), url_decode(v)))
        .collect()
}

fn url_decode(s: &str) -> String {
    let hex = |b: u8| (b as char).to_digit(16);
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        match (
            bytes[i],
            bytes.get(i + 1).and_then(|&b| hex(b)),
            bytes.get(i + 2).and_then(|&b| hex(b)),
        ) {
            (b'+', _, _) => out.push(b' '),
            (b'%', Some(hi), Some(lo)) => {
                out.push((hi * 16 + lo) as u8);
                i += 2;
            }
            (b, _, _) => out.push(b),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The page: every waiting state with its picture (or values) and its form; or, with none
/// waiting, a note that reloads itself until the run asks again.
fn page(shown: &Shown) -> String {
    let mut html = String::from(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>qe-dagger: label states</title>\
         <style>body{font-family:sans-serif;margin:2em} .state{border:1px solid #ccc;padding:1em;margin:1em 0} \
         button{margin:0.2em;padding:0.5em 1em} .refused{color:#b00}</style>",
    );
    if shown.waiting.is_empty() {
        html.push_str(
            "<meta http-equiv=\"refresh\" content=\"2\"></head><body><h1>No state to label</h1>\
             <p>The learner is training or rolling out; this page reloads itself until it asks again.</p>",
        );
    } else {
        html.push_str(&format!(
            "</head><body><h1>{} state{} to label ({})</h1>",
            shown.waiting.len(),
            if shown.waiting.len() == 1 { "" } else { "s" },
            escape(&shown.env)
        ));
        let space = &shown.space;
        for w in &shown.waiting {
            html.push_str(&format!("<div class=\"state\"><h2>query {}</h2>", w.n));
            match &w.picture {
                Some(_) => html.push_str(&format!("<img src=\"/picture/{}\" alt=\"query {}\"><br>", w.n, w.n)),
                None => html.push_str(&format!("<p>the state: {}</p>", escape(&format!("{:?}", w.values)))),
            }
            if let Some(why) = &w.refused {
                html.push_str(&format!("<p class=\"refused\">{}; again</p>", escape(why)));
            }
            html.push_str(&format!(
                "<form method=\"post\" action=\"/answer\"><input type=\"hidden\" name=\"n\" value=\"{}\">",
                w.n
            ));
            match (space, shown.names) {
                (Space::Discrete { n }, names) => {
                    for i in 0..*n {
                        let label = names
                            .and_then(|names| names.get(i))
                            .map_or(i.to_string(), |s| format!("{i} {s}"));
                        html.push_str(&format!(
                            "<button type=\"submit\" name=\"action\" value=\"{i}\">{}</button>",
                            escape(&label)
                        ));
                    }
                }
                (Space::Box { .. }, _) => html.push_str(&format!(
                    "<input name=\"action\" size=\"40\" placeholder=\"{}\"> <button type=\"submit\">answer</button>",
                    escape(&choices(space, None))
                )),
            }
            html.push_str("</form></div>");
        }
    }
    html.push_str("</body></html>");
    html
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn form_fields_are_url_decoded() {
        assert_eq!(
            form_fields("n=3&action=0.5%2C+-1"),
            vec![("n".into(), "3".into()), ("action".into(), "0.5, -1".into())]
        );
        assert_eq!(url_decode("100%"), "100%");
        assert_eq!(url_decode("%zz"), "%zz");
        assert_eq!(url_decode("a%20b"), "a b");
    }
}
