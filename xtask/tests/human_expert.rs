//! `cargo xtask human-expert`: a person labelling queried states, at a terminal (answers typed
//! in files here) or on the local web page (HTTP requests here), with every answer cached so a
//! rerun asks nothing twice.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("qe-xtask-human-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// `human-expert` on PointMass with its cache, the person's typed answers and the questions
/// shown in files; stdin, stdout and stderr piped.
fn at_a_terminal(cache: &Path, answers: &Path, prompts: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.args(["human-expert", "--env", "point-mass", "--cache"])
        .arg(cache)
        .arg("--answers")
        .arg(answers)
        .arg("--prompts")
        .arg(prompts)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

/// One HTTP/1.1 request to `address`; the response's head and body.
fn http(address: &str, request: &str) -> (String, Vec<u8>) {
    use std::io::{Read, Write};
    let mut stream = std::net::TcpStream::connect(address).unwrap();
    stream.write_all(request.as_bytes()).unwrap();
    let mut response = Vec::new();
    stream.read_to_end(&mut response).unwrap();
    let split = response.windows(4).position(|w| w == b"\r\n\r\n").unwrap();
    (
        String::from_utf8_lossy(&response[..split]).to_string(),
        response[split + 4..].to_vec(),
    )
}

fn post_answer(address: &str, n: usize, action: &str) -> String {
    let body = format!("n={n}&action={action}");
    let request = format!(
        "POST /answer HTTP/1.1\r\nHost: x\r\nContent-Type: application/x-www-form-urlencoded\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    );
    http(address, &request).0
}

fn page(address: &str) -> String {
    let (head, body) = http(address, "GET / HTTP/1.1\r\nHost: x\r\n\r\n");
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    String::from_utf8(body).unwrap()
}

#[test]
fn a_person_labels_a_batch_on_a_web_page_and_a_rerun_reads_the_cache() {
    use std::io::{BufRead, Write};
    let dir = temp_dir("web");
    std::fs::create_dir_all(&dir).unwrap();
    let (cache, prompts) = (dir.join("answers.jsonl"), dir.join("shown.txt"));
    std::fs::write(&prompts, "").unwrap();
    // Three states, the first twice; the second as a compact array ([-0.7, 0, 0.3, 0.3]).
    let second = il_experts::Encoding::Compact.write(&il_core::Observation::vector(vec![-0.7, 0.0, 0.3, 0.3]));
    let batch = format!(
        r#"{{"batch":[{{"obs":[0.1,0.2,0.5,-0.5],"expert_obs":[0.1,0.2,0.5,-0.5]}},{{"obs":{second},"expert_obs":{second}}},{{"obs":[0.1,0.2,0.5,-0.5],"expert_obs":[0.1,0.2,0.5,-0.5]}}]}}"#
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["human-expert", "--env", "point-mass", "--web", "127.0.0.1:0", "--cache"])
        .arg(&cache)
        .arg("--prompts")
        .arg(&prompts)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    writeln!(stdin, "{batch}").unwrap();
    let address = loop {
        let shown = std::fs::read_to_string(&prompts).unwrap();
        if let Some(at) = shown.find("http://") {
            break shown[at + 7..].split('/').next().unwrap().to_string();
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    // The page waits for the batch, then shows its two distinct states, each with its picture
    // and the actions by name.
    let shown = loop {
        let shown = page(&address);
        if !shown.contains("No state to label") {
            break shown;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    assert!(shown.contains("2 states to label (point-mass)"), "{shown}");
    assert!(
        shown.contains(r#"<img src="/picture/1""#) && shown.contains(r#"<img src="/picture/2""#),
        "{shown}"
    );
    assert!(shown.contains(r#"value="1">1 -x</button>"#), "{shown}");
    let (head, png) = http(&address, "GET /picture/2 HTTP/1.1\r\n\r\n");
    assert!(head.contains("image/png") && png.starts_with(b"\x89PNG"), "{head}");
    // A refused answer is shown and asked again; the others are taken in any order.
    assert!(post_answer(&address, 2, "9").starts_with("HTTP/1.1 303"));
    assert!(page(&address).contains("discrete action 9 is not in 0..4; again"));
    post_answer(&address, 2, "-y");
    post_answer(&address, 1, "%2Bx");
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    stdout.read_line(&mut line).unwrap();
    assert_eq!(line, "{\"actions\":[0,3,0]}\n");
    assert!(page(&address).contains("No state to label"));
    drop(stdin);
    assert!(child.wait().unwrap().success());
    assert_eq!(std::fs::read_to_string(&cache).unwrap().lines().count(), 2);

    // Rerun on the terminal with no answers to give: everything comes from the cache.
    let answers = dir.join("typed.txt");
    std::fs::write(&answers, "").unwrap();
    let mut child = at_a_terminal(&cache, &answers, &prompts).spawn().unwrap();
    writeln!(child.stdin.take().unwrap(), "{batch}").unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout), "{\"actions\":[0,3,0]}\n");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_person_answers_each_query_once_with_its_picture_and_a_rerun_reads_the_cache() {
    let dir = temp_dir("terminal");
    std::fs::create_dir_all(&dir).unwrap();
    let (cache, pictures) = (dir.join("answers.jsonl"), dir.join("pictures"));
    let (answers, prompts) = (dir.join("typed.txt"), dir.join("shown.txt"));
    let queries = concat!(
        r#"{"obs":[0.1,0.2,0.5,-0.5],"expert_obs":[0.1,0.2,0.5,-0.5]}"#,
        "\n",
        r#"{"obs":[-0.7,0.0,0.3,0.3],"expert_obs":[-0.7,0.0,0.3,0.3]}"#,
        "\n"
    );
    let ask = |typed: &str| {
        std::fs::write(&answers, typed).unwrap();
        let mut child = at_a_terminal(&cache, &answers, &prompts).spawn().unwrap();
        use std::io::Write;
        child.stdin.take().unwrap().write_all(queries.as_bytes()).unwrap();
        child.wait_with_output().unwrap()
    };
    std::fs::write(&prompts, "").unwrap();
    // A wrong answer is asked again; a name is as good as a number.
    let o = ask("7\n2\n-x\n");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout), "{\"action\":2}\n{\"action\":1}\n");
    let shown = std::fs::read_to_string(&prompts).unwrap();
    assert!(
        shown.contains("query 1: the state is drawn in") && shown.contains("query-1.png"),
        "{shown}"
    );
    assert!(
        shown.contains("0 +x, 1 -x, 2 +y, 3 -y") && shown.contains("not in 0..4; again"),
        "{shown}"
    );
    assert!(
        std::fs::read(pictures.join("query-2.png"))
            .unwrap()
            .starts_with(b"\x89PNG")
    );
    // Rerun after an interruption: nothing is asked again.
    let o = ask("");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout), "{\"action\":2}\n{\"action\":1}\n");
    assert_eq!(std::fs::read_to_string(&cache).unwrap().lines().count(), 2);
    std::fs::remove_dir_all(&dir).unwrap();
}
